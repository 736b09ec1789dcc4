"""UCB1, the selection rule at decision nodes and at the extended root (paper eq. 1, alg. 2).

The paper prints argmin; the reward is maximised, so this is argmax_i V_i + C sqrt(ln N / n_i).
"""
from __future__ import annotations

import math
from typing import Protocol, Sequence, TypeVar


class _Scored(Protocol):
    value: float
    visits: int


T = TypeVar("T", bound=_Scored)


def ucb_score(value: float, visits: int, parent_visits: int, c: float) -> float:
    """V_i + C * sqrt(ln N / n_i); an unvisited child scores +inf so it is tried first."""
    if visits <= 0:
        return math.inf
    return value + c * math.sqrt(math.log(max(parent_visits, 1)) / visits)


def select_ucb(children: Sequence[T], parent_visits: int, c: float) -> T:
    """The child with the highest UCB1 score; ties go to the earliest child (determinism)."""
    if not children:
        raise ValueError("select_ucb needs at least one child")
    return max(children, key=lambda ch: ucb_score(ch.value, ch.visits, parent_visits, c))
