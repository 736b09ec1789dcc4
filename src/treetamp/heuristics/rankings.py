"""One ranking of seeds (placements, bases) walked by every decision node that shares it.

Several decision nodes of the same box in the same scene (one below each grasp retry or
pick base upstream) rank their seeds alike; the ranking is computed once
(`LearnedPolicy._ranked`) and each node walks it with its own cursor.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

FRESH_FIRST = 8                  # a new node's first seed: the best unpassed of this many


class Rankings:
    """The nodes' cursors and, per ranking, the seeds some node widened past."""

    def __init__(self) -> None:
        self._cursors: dict[tuple, _Cursor] = {}
        self._passed: dict[tuple, set[bytes]] = {}

    def first_untried(self, key, ranked: Sequence[np.ndarray], tried: Sequence[Any]) -> np.ndarray | None:
        """The best seed of a ranking not in `tried` (compared exactly), or None.

        Several decision nodes (grasp retries) share one ranking; each proposes its own next
        seed. A node's tried list only grows at its end, so each node keeps what it has seen:
        rebuilding the set per call was 64 us, most of an unreachable target's iterations.

        A node that asks again has found its seeds not enough (the search widens a node only
        after failures below it): they are *passed* for the ranking. A new node of the same
        ranking (the same box set down in the same scene, below another choice upstream)
        starts at the best seed of the first FRESH_FIRST that no node has passed, then goes
        on in rank order: clutter18-0-001 had three placement nodes of one box, each trying
        the same two spots, whose arm hit the table 48 times."""
        if not tried:
            passed = self._passed.get(key)
            if passed:
                for s in ranked[:FRESH_FIRST]:
                    if s.tobytes() not in passed:
                        return s
            return ranked[0] if len(ranked) else None
        passed = self._passed.setdefault(key, set())
        cur = self._cursors.get((key, id(tried[0])))
        if cur is None or cur.first is not tried[0] or len(tried) < cur.n or tried[cur.n - 1] is not cur.last:
            cur = self._cursors[(key, id(tried[0]))] = _Cursor(tried[0])
        fresh = [np.asarray(t, dtype=float).tobytes() for t in tried[cur.n:]]
        cur.seen.update(fresh)
        passed.update(fresh)
        cur.n, cur.last = len(tried), tried[-1]
        while cur.i < len(ranked) and ranked[cur.i].tobytes() in cur.seen:
            cur.i += 1
        return ranked[cur.i] if cur.i < len(ranked) else None


@dataclass
class _Cursor:
    """One decision node's walk down a shared base ranking: the first seed it took (its
    identity), how much of its tried list was read, the seeds seen, the next index to test."""

    first: Any
    n: int = 0
    last: Any = None
    seen: set = field(default_factory=set)
    i: int = 0
