"""Decision policies: what NEW-CHILD asks for the next value at a decision node."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from treetamp.search.interfaces import Decision
from treetamp.skeleton.types import Step


@dataclass(frozen=True)
class RandomPolicy:
    """The paper's baseline: blind, uniform choices.

    Discrete: uniform among the untried choices (None when all are tried). Continuous: a
    uniform seed in [0, 1)^dim; the stream maps it to a value (e.g. a base pose in the ring
    the arm reaches). Discrete choices are compared with ==, so they should be plain values.
    """

    name: str = "random"

    def propose(self, step: Step, decision: Decision, bindings: Mapping[str, Any],
                tried: Sequence[Any], rng: np.random.Generator) -> Any:
        if decision.kind == "discrete":
            untried = [c for c in decision.choices if c not in tried]
            if not untried:
                return None
            return untried[int(rng.integers(len(untried)))]
        return rng.random(decision.dim)
