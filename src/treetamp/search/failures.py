"""What went wrong during a search: complete counts, and a capped list of distinct records."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Hashable

from treetamp.search.interfaces import Failure


@dataclass
class FailureLog:
    cap: int = 200
    counts: Counter[tuple[str, str]] = field(default_factory=Counter)
    _records: dict[Hashable, Failure] = field(default_factory=dict)

    def add(self, failure: Failure) -> None:
        self.counts[(failure.step, failure.reason)] += 1
        if len(self._records) >= self.cap:
            return
        try:
            key: Hashable = failure
            hash(key)
        except TypeError:  # a runner put something unhashable in its Failure
            key = repr(failure)
        self._records.setdefault(key, failure)

    @property
    def records(self) -> list[Failure]:
        return list(self._records.values())
