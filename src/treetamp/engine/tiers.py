"""Skeleton sources over growing problems (`Tiers`): picking alone, then picking and placing;
each tier an engine.skeletons.SkeletonSource, the next one opened only when it is needed."""
from __future__ import annotations

from collections import Counter

from treetamp.engine.skeletons import SkeletonSource
from treetamp.skeleton.generate import SkeletonReport
from treetamp.skeleton.types import Skeleton


class Tiers:
    """Skeleton sources over growing problems, e.g. picking alone, then picking and placing.

    The next source is asked only when the one before has no skeleton left (K* said so), so
    a problem the small space solves never pays for the large one. Every skeleton of every
    tier is still handed out in turn: nothing is lost. Targeted questions go to the last
    tier, the only one that can move what is blamed; blame that arrives before it is active
    is kept and asked about the moment it starts, before its own first round.
    """

    def __init__(self, sources: list, need_blame: bool = True) -> None:
        """`sources`: SkeletonSources, the first one built; a later one may be a zero-argument
        callable that builds it when its tier opens (a problem never needed is never parsed)."""
        if not sources or not hasattr(sources[0], "targeted"):
            raise ValueError("Tiers needs at least one source, the first one built")
        self.sources = list(sources)
        # The last tier opens only once a failure has blamed something it could move: with
        # nothing in the way (an unreachable target) it would only add futile skeletons.
        self.need_blame = need_blame
        self.waiting = False          # a tier is exhausted, the last one waits for blame
        self.active = 0
        self._front: list[Skeleton] = []
        self._blame: Counter | None = None
        self._refuted: set = set()

    def __iter__(self) -> "Tiers":
        return self

    def __next__(self) -> Skeleton:
        while True:
            if self._front:
                return self._front.pop(0)
            try:
                return next(self.sources[self.active])
            except StopIteration:
                if self.active + 1 >= len(self.sources):
                    raise
                # A tier that had no skeleton at all can never fail and blame anything
                # (a box under another cannot be picked without unstacking): go on at once.
                if (self.need_blame and self.active + 2 == len(self.sources) and not self._blame
                        and self.sources[self.active].seen > 0):
                    self.waiting = True
                    raise
                self._advance()

    def _build(self, i: int):
        src = self.sources[i]
        if not hasattr(src, "targeted"):             # a factory: build the tier now
            src = self.sources[i] = src()
        # One budget for all tiers: a tier opened late gets what is left, not a new budget.
        src.deadline = min(src.deadline, self.sources[0].deadline)
        # A skeleton a smaller tier handed out is not new.
        src._seen, src._actions = self.sources[0]._seen, self.sources[0]._actions
        return src

    def _advance(self) -> None:
        self.waiting = False
        self.active += 1
        src = self._build(self.active)
        if self._refuted and hasattr(src, "refute"):
            self._front += src.refute(self._refuted)
        if self._blame and self.active == len(self.sources) - 1:
            self._front += self.sources[self.active].targeted(self._blame)

    def ready(self) -> int:
        return len(self._front) + self.sources[self.active].ready()

    def plan_round(self) -> bool:
        return self.sources[self.active].plan_round()

    def refute(self, refuted) -> list[Skeleton]:
        self._refuted |= set(refuted)
        for i, other in enumerate(self.sources):
            if i != self.active and hasattr(other, "note_refuted"):
                other.note_refuted(refuted)      # the last tier, asked targeted questions early
        src = self.sources[self.active]
        return src.refute(refuted) if hasattr(src, "refute") else []

    def targeted(self, blame: Counter) -> list[Skeleton]:
        self._blame = blame                 # with its obstructions (search/blame.Blame)
        if self.waiting and self._blame:     # the blame the last tier waited for
            self._advance()
            sk = next(self, None)
            return [sk] if sk is not None else []
        if self.active < len(self.sources) - 1:
            standing = getattr(blame, "obstructions", None) or ()
            if len({o.before for o in standing if o.before is not None}) < 2:
                # One target in the way of something (rearrange's pocket): the smaller tier
                # runs dry first, as before; asking the last tier at once there sent
                # rearrange-0-003 from 0.9 s to no plan in 60 s.
                return []
            # A confirmed obstruction (a fact in the way of a named action, search/blame.py):
            # the last tier's targeted question is asked now, while the smaller tier goes on
            # handing out its skeletons. Waiting for it to run dry cost clutter of 18 its
            # budget: 6 targets give 720 orderings, 160 of them planned and opened, each
            # failing at its first grasp, before the blockers could be moved.
            return self._build(len(self.sources) - 1).targeted(blame)
        return self.sources[self.active].targeted(blame)

    def _built(self) -> list[SkeletonSource]:
        # The last tier may be built early (asked a targeted question before it is active).
        return [s for i, s in enumerate(self.sources) if i <= self.active or hasattr(s, "targeted")]

    @property
    def reports(self) -> list[SkeletonReport]:
        return [r for s in self._built() for r in s.reports]

    @property
    def budget_ended(self) -> bool:
        return any(s.budget_ended for s in self._built())

    @property
    def planner_calls(self) -> int:
        return sum(s.planner_calls for s in self._built())

    @property
    def seen(self) -> int:
        return len(self.sources[0]._seen)          # shared by the tiers
