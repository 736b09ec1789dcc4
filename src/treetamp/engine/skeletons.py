"""The engine's skeleton source: K*'s answers planned lazily, and targeted ones for blame.

Rounds: k skeletons first; when the search has opened them all, 2k, 4k, ... up to max_k
(each round re-asks K*, whose cache makes the repeat cheap, and yields only new ones).

Targeted skeletons: when failures blame real objects that a branch never acts on (the
search's failure-guided rule, mcts._Skeletons), every initial fluent fact made only of
blamed objects, e.g. `(AtPose b p-b)` of the block standing where `a` must go, gets its own
question to K*: the same problem with the goal `GOAL and (not FACT)`. Every plan of that
goal is a plan of the original, and its cheapest ones are exactly "move b away first":
K* would list them only after many equal-cost detours of the original goal. With two or more
facts blamed, their conjunction gets a question too ("move both boxes in front"). They go
to the front of the queue; nothing is dropped from it.

Budget: every K* call gets what is left of the source's deadline (a later tier shares the
first one's). K* running out of it is no fault: it means "no more skeletons for now", the
source stops planning and says so (`budget_ended`), and the search reports "time".
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import replace
from treetamp.lang.ast import And, Atom, Not
from treetamp.skeleton.generate import SkeletonReport, generate_skeletons
from treetamp.skeleton.kstar import PlannerTimeout
from treetamp.skeleton.types import Skeleton

TARGETED_K = 10
# Plans asked of K* at most per targeted question (its doubling loop stops there).
TARGETED_MAX_ASK = 10
# Failures an object must be named in before a targeted question is asked for it: one
# unlucky sample (a block set down next to another) is not yet a blocker.
TARGET_MIN_BLAME = 1


class SkeletonSource:
    def __init__(self, problem, pddl, decided, fluents: frozenset, k: int, max_k: int,
                 max_levels: int, timeout_s: float, deadline: float | None = None) -> None:
        """`deadline` (time.monotonic()) overrides now + timeout_s: the solve's own end."""
        self.problem, self.pddl, self.decided = problem, pddl, decided
        self.fluents = fluents            # the initial fluent facts
        self.k, self.max_k, self.max_levels, self.timeout_s = k, max_k, max_levels, timeout_s
        # Every K* call gets what is left of the budget, not the whole of it again.
        self.deadline = time.monotonic() + timeout_s if deadline is None else deadline
        self.budget_ended = False         # a K* call ran out of the budget: no more rounds
        self.reports: list[SkeletonReport] = []
        self._seen: set[tuple[str, ...]] = set()
        self._asked: set[tuple[str, ...]] = set()
        self._actions: set[tuple[str, ...]] = set()
        self._buffer: list[Skeleton] = []
        self._next_k = k
        self._done = False

    def _ask(self, pddl, k: int, max_ask: int = 2000) -> SkeletonReport:
        """K*'s skeletons for `pddl`; none, and `budget_ended`, when the budget ran out first
        (a cached answer is still served with no time left: it costs nothing)."""
        try:
            rep = generate_skeletons(self.problem.domain, self.problem.streams, pddl, k=k,
                                     max_levels=self.max_levels,
                                     timeout_s=self.deadline - time.monotonic(),
                                     decided=self.decided, max_ask=max_ask)
        except PlannerTimeout:
            self.budget_ended = self._done = True
            rep = SkeletonReport([], planner_calls=1)
        self.reports.append(rep)
        return rep

    def _new(self, skeletons) -> list[Skeleton]:
        """The skeletons not handed out before; those whose actions repeat an earlier one's
        (the same moves, another stream certifying a fact) go after the rest of the batch."""
        fresh, repeats = [], []
        for sk in skeletons:
            key = tuple(map(str, sk.operators))
            if key in self._seen:
                continue
            self._seen.add(key)
            acts = tuple(map(str, sk.actions))
            (repeats if acts in self._actions else fresh).append(sk)
            self._actions.add(acts)
        return fresh + repeats

    def plan_round(self) -> bool:
        """Plan the next round (k, 2k, ... max_k); False when the space is done."""
        if self._done:
            return False
        rep = self._ask(self.pddl, self._next_k)
        self._buffer += self._new(rep.skeletons)
        # Only K*'s own "no more plans" ends the rounds: generate's stall rule (no new skeleton
        # in the second half of an answer) is a guess that small k's get wrong.
        if rep.planner_exhausted or self._next_k >= self.max_k:
            self._done = True
        self._next_k = min(self._next_k * 2, self.max_k)
        return True

    def __iter__(self) -> "SkeletonSource":
        return self

    def __next__(self) -> Skeleton:
        while not self._buffer:
            if not self.plan_round():
                raise StopIteration
        return self._buffer.pop(0)

    def ready(self) -> int:
        """Skeletons planned and not handed out yet."""
        return len(self._buffer)

    def targeted(self, blame: Counter) -> list[Skeleton]:
        """Skeletons that undo the initial fluent facts the blamed objects make up: each one,
        and, once two or more are blamed, all of them at once (two boxes in front of a
        third: K* would list "move both" only after every "move one" detour)."""
        out: list[Skeleton] = []
        blamed = [f for f in sorted(self.fluents)
                  if len(f) >= 2 and all(blame[a] >= TARGET_MIN_BLAME for a in f[1:])]
        for f in blamed:
            if f in self._asked:
                continue
            self._asked.add(f)
            out += self._undo((f,))
        every = tuple(blamed)
        if len(every) >= 2 and every not in self._asked:
            self._asked.add(every)
            out = self._undo(every) + out
        return out

    def _undo(self, facts) -> list[Skeleton]:
        goal = And((self.pddl.goal,) + tuple(Not(Atom(f[0], tuple(f[1:]))) for f in facts))
        rep = self._ask(replace(self.pddl, goal=goal), TARGETED_K, TARGETED_MAX_ASK)
        return self._new(rep.skeletons)

    @property
    def planner_calls(self) -> int:
        return sum(r.planner_calls for r in self.reports)

    @property
    def seen(self) -> int:
        return len(self._seen)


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
                if self.need_blame and self.active + 2 == len(self.sources) and not self._blame:
                    self.waiting = True
                    raise
                self._advance()

    def _advance(self) -> None:
        self.waiting = False
        self.active += 1
        src = self.sources[self.active]
        if not hasattr(src, "targeted"):             # a factory: build the tier now
            src = self.sources[self.active] = src()
        # One budget for all tiers: a tier opened late gets what is left, not a new budget.
        src.deadline = min(src.deadline, self.sources[0].deadline)
        # A skeleton a smaller tier handed out is not new.
        src._seen, src._actions = self.sources[0]._seen, self.sources[0]._actions
        if self._blame and self.active == len(self.sources) - 1:
            self._front += self.sources[self.active].targeted(self._blame)

    def ready(self) -> int:
        return len(self._front) + self.sources[self.active].ready()

    def plan_round(self) -> bool:
        return self.sources[self.active].plan_round()

    def targeted(self, blame: Counter) -> list[Skeleton]:
        self._blame = Counter(blame)
        if self.waiting and self._blame:     # the blame the last tier waited for
            self._advance()
            sk = next(self, None)
            return [sk] if sk is not None else []
        if self.active < len(self.sources) - 1:
            return []
        return self.sources[self.active].targeted(blame)

    def _built(self) -> list[SkeletonSource]:
        return self.sources[:self.active + 1]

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
