"""The engine's skeleton source: K*'s answers planned lazily, and targeted ones for blame.

Rounds: k skeletons first; when the search has opened them all, 2k, 4k, ... up to max_k
(each round re-asks K*, whose cache makes the repeat cheap, and yields only new ones).

Targeted skeletons: when the search confirms an obstruction (search/blame.py: an initial
fluent fact such as `(AtPose b p-b)` of the block standing where `a` must go, and the action
the failed step was for), it gets its own question to K* (engine/targeted.py): the same
problem in which that fact must be undone, before that action. Every plan of it is a plan
of the original, and its cheapest ones are exactly "move b away first": K* would list them
only after many equal-cost detours of the original goal. With two or more obstructions,
their conjunction gets a question too ("move both boxes in front"). They go to the front of
the queue; nothing is dropped from it.

Budget: every K* call gets what is left of the source's deadline (a later tier shares the
first one's). K* running out of it is no fault: it means "no more skeletons for now", the
source stops planning and says so (`budget_ended`), and the search reports "time".
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from treetamp.engine.targeted import question, rename
from treetamp.search.blameplan import is_wildcard, matches
from treetamp.skeleton.generate import SkeletonReport, generate_skeletons
from treetamp.skeleton.instantiate import SMALL, condition_on_fluents, instantiate
from treetamp.skeleton.kstar import PlannerTimeout
from treetamp.skeleton.types import Skeleton

TARGETED_K = 10
# Plans asked of K* at most per targeted question (its doubling loop stops there).
TARGETED_MAX_ASK = 10


def _cheapest(skeletons: list[Skeleton]) -> tuple[list[Skeleton], list[Skeleton]]:
    """(those of the least cost, the others), each in order."""
    if not skeletons:
        return [], []
    least = min(sk.cost for sk in skeletons)
    return ([sk for sk in skeletons if sk.cost <= least + 1e-9],
            [sk for sk in skeletons if sk.cost > least + 1e-9])


def _refuted(inst, opt, refuted) -> bool:
    """Whether an optimistic test instance matches a refuted pattern."""
    for r in refuted:
        if r.stream != inst.stream or len(r.inputs) != len(inst.inputs):
            continue
        for want, got in zip(r.inputs, inst.inputs):
            if isinstance(want, tuple):
                maker = opt.producer.get(got)
                if maker is None or (maker.stream, maker.inputs) != want:
                    break
            elif want != got:
                break
        else:
            return True
    return False


@dataclass(frozen=True)
class _Undo:
    """An obstruction named by objects alone: undo the fact at some point."""

    fact: tuple
    before: None = None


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
        self._asked: set[frozenset] = set()      # (fact, before) sets asked about
        self._actions: set[tuple[str, ...]] = set()
        self._buffer: list[Skeleton] = []
        self._round: SkeletonReport | None = None     # the round being handed out
        self._rest = None                 # its skeletons not built yet
        self._repeats: list[Skeleton] = []
        self._next_k = self._asked_k = k
        self._done = False
        self._refuted: set = set()        # tests known false on a stream instance's outputs

    def _ask(self, pddl, k: int, max_ask: int = 2000, domain=None, streams=None,
             cheapest_only: bool = False, lazy: bool = False) -> SkeletonReport:
        """K*'s skeletons for `pddl`; none, and `budget_ended`, when the budget ran out first
        (a cached answer is still served with no time left: it costs nothing)."""
        if self.budget_ended:               # K* ran out of it once: no more questions
            return SkeletonReport([])
        if self._too_late():
            self.budget_ended = self._done = True
            return SkeletonReport([])
        domain, streams = domain or self.problem.domain, streams or self.problem.streams
        try:
            rep = generate_skeletons(domain, streams, pddl, k=k, max_levels=self.max_levels,
                                     timeout_s=self.deadline - time.monotonic(),
                                     decided=self._decided(domain, streams, pddl), max_ask=max_ask,
                                     cheapest_only=cheapest_only, lazy=lazy)
        except PlannerTimeout:
            self.budget_ended = self._done = True
            rep = SkeletonReport([], planner_calls=1)
        self.reports.append(rep)
        return rep

    def _too_late(self) -> bool:
        """A large problem (SMALL instances or more) with less time left than its last round
        took: instantiating it again alone would overrun the budget (unfactored: a round begun
        0.1 s before the deadline matched its layers for a second past it; instantiation looks
        at the deadline only between batches). A small one is always asked: milliseconds, and
        a cached answer is served with no time left."""
        last = next((r for r in reversed(self.reports) if r.instances >= SMALL), None)
        return last is not None and self.deadline - time.monotonic() < last.time_s

    def _new(self, skeletons) -> list[Skeleton]:
        """The skeletons not handed out before; those whose actions repeat an earlier one's
        (the same moves, another stream certifying a fact) go after the rest of the batch."""
        fresh, repeats = [], []
        self._sort(skeletons, fresh, repeats)
        return fresh + repeats

    def _sort(self, skeletons, fresh: list, repeats: list) -> None:
        """Each skeleton not handed out before onto `fresh`, or `repeats` when its actions
        repeat an earlier one's."""
        for sk in skeletons:
            key = tuple(map(str, sk.operators))
            if key in self._seen:
                continue
            self._seen.add(key)
            acts = tuple(map(str, sk.actions))
            (repeats if acts in self._actions else fresh).append(sk)
            self._actions.add(acts)

    def plan_round(self) -> bool:
        """Plan the next round (k, 2k, ... max_k); False when the space is done.

        The round's first skeleton is built now, the others as they are handed out
        (`_pull`): the search opens one or two of a round's k on most problems, and each
        costs a replay of its plan (~30 ms for sorting's 80 actions)."""
        self._finish_round()
        if self._done:
            return False
        rep = self._ask(self.pddl, self._next_k, lazy=True)
        self._round, self._repeats = rep, []
        self._admit(rep.skeletons)
        self._rest = rep.rest
        self._asked_k, self._next_k = self._next_k, min(self._next_k * 2, self.max_k)
        if self._rest is None:
            self._end_round()
        return True

    def _admit(self, skeletons) -> None:
        """Into the queue unless handed out before; a repeat waits for the end of its round."""
        self._sort(skeletons, self._buffer, self._repeats)

    def _pull(self) -> None:
        """Build the round's next skeleton; at its end, the round's repeats join the queue."""
        try:
            sk = next(self._rest, None)
        except PlannerTimeout:             # a doubled K* question past the budget
            self.budget_ended = self._done = True
            sk = None
        if sk is None:
            self._end_round()
        else:
            self._admit([sk])

    def _end_round(self) -> None:
        self._rest = None
        self._buffer += self._repeats
        self._repeats = []
        # Only K*'s own "no more plans" ends the rounds: generate's stall rule (no new skeleton
        # in the second half of an answer) is a guess that small k's get wrong.
        if self._round is not None and (self._round.planner_exhausted or self._asked_k >= self.max_k):
            self._done = True
        self._round = None

    def _finish_round(self) -> None:
        """Build what is left of the round being handed out."""
        while self._rest is not None:
            self._pull()

    def __iter__(self) -> "SkeletonSource":
        return self

    def __next__(self) -> Skeleton:
        while not self._buffer:
            if self._rest is not None:
                self._pull()
            elif not self.plan_round():
                raise StopIteration
        return self._buffer.pop(0)

    def ready(self) -> int:
        """Skeletons planned and not handed out yet (the round being built is finished)."""
        self._finish_round()
        return len(self._buffer)

    def refute(self, refuted) -> list[Skeleton]:
        """Tests refuted by the search (search/blameplan.Refutation: false on every output of a
        stream instance) are not assumed any more: the rounds start again from k on the
        problem without them, and this round's new skeletons are returned (they go first).
        The old ones stay in the queue: a refutation reorders, it never loses a plan."""
        new = set(refuted) - self._refuted
        if not new or self.budget_ended:
            return []
        self.note_refuted(new)
        self._finish_round()
        self._next_k, self._done = self.k, False
        before = len(self._buffer)
        self.plan_round()
        self._finish_round()
        got = self._buffer[before:]
        del self._buffer[before:]
        # The cheapest go first; the others are the new space's too: ahead of the old ones.
        front, rest = _cheapest(got)
        self._buffer[:0] = rest
        return front

    def note_refuted(self, refuted) -> None:
        """Plan without `refuted` from now on, targeted questions too: one asked before a
        stuck step was refuted (search/stuck.py) is asked again, since its answer may count
        on that step (move the blocker nobody can take)."""
        new = set(refuted) - self._refuted
        self._refuted |= new
        if any(is_wildcard(r) for r in new):
            self._asked.clear()

    def _decided(self, domain, streams, pddl) -> tuple:
        """The decided stream instances: the eager tests, and the optimistic instances of
        refuted tests (their placeholders named as the instantiation names them: it is
        deterministic, and skipping a test, which makes no placeholder, renames none that
        its makers made)."""
        if not self._refuted:
            return self.decided
        wild = [r for r in self._refuted if is_wildcard(r)]
        tests = [r for r in self._refuted if not r.certain and not is_wildcard(r)]
        dom, st = condition_on_fluents(domain, streams)
        keys: set = set()
        for _ in range(3 if tests or wild else 0):
            opt = instantiate(dom, st, pddl, max_levels=self.max_levels,
                              decided=set(self.decided) | keys, deadline=self.deadline)
            found = {(i.stream, i.inputs) for i in opt.instances
                     if (not i.outputs and _refuted(i, opt, tests))
                     or (i.outputs and any(matches(r, i.stream, i.inputs) for r in wild))}
            if not found - keys:
                break
            keys |= found
        keys |= {(r.stream, tuple(r.inputs)) for r in self._refuted
                 if all(isinstance(x, str) for x in r.inputs) and not is_wildcard(r)}   # generators that gave nothing
        return tuple(self.decided) + tuple(sorted(keys))

    def targeted(self, blame: Counter) -> list[Skeleton]:
        """Skeletons that undo what is in the way, in time: one question per obstruction
        (`blame.obstructions`, search/blame.py), and, once two or more stand, one for all of
        them at once (two boxes in front of a third: K* would list "move both" only after
        every "move one" detour). A plain Counter of objects (no obstructions) stands for
        the initial fluent facts made only of blamed objects, each to be undone at some
        point.

        Where two or more obstructions stand in the way of one action (the two boxes that
        each close all but one side of a target), the first question is "one of each
        action's facts undone" (`any_of`): its cheapest plans move one box per target, where
        "all at once" moves every blamed box and its size grows with each (clutter of 18: 12
        boxes moved for 6 targets). The obstructions of such groups get no question of their
        own (any_of's answers hold theirs), and "all at once" waits for the next call: on a
        large problem every question is a K* call of seconds."""
        # The round being handed out is built first: its skeletons were planned before these,
        # and one a question finds again keeps the place it had.
        self._finish_round()
        out: list[Skeleton] = []
        standing = getattr(blame, "obstructions", None)
        if standing is None:
            standing = [_Undo(f) for f in sorted(self.fluents)
                        if len(f) >= 2 and all(blame[a] >= 1 for a in f[1:])]
        obs = sorted(standing, key=lambda o: (o.fact, str(o.before)))
        obs = [o for o in obs if tuple(o.fact) in self.fluents]
        groups = Counter(o.before for o in obs if o.before is not None)
        every = frozenset((o.fact, o.before) for o in obs)
        # Two or more targets each with two or more boxes in the way (clutter); one target
        # behind two boxes (rearrange's pocket) plans as before: every box first, then both.
        grouped = sum(n >= 2 for n in groups.values()) >= 2
        front: list[Skeleton] = []
        if grouped:
            key = ("any",) + tuple(sorted(every, key=str))
            if key not in self._asked:
                self._asked.add(key)
                front = self._undo(obs, any_of=True)
        for o in obs:
            key = frozenset({(o.fact, o.before)})
            if key in self._asked or (grouped and o.before is not None and groups[o.before] >= 2):
                continue
            self._asked.add(key)
            out += self._undo((o,))
        if len(every) >= 2 and every not in self._asked:
            # Asked in the same call even after "one of each": where a target needs both
            # boxes gone (a pocket in rearrange), waiting for the next call cost rearrange-0-000
            # 40 s (0.9 s before the grouped question came).
            self._asked.add(every)
            out = self._undo(obs) + out
        return front + out

    def _undo(self, obstructions, any_of: bool = False) -> list[Skeleton]:
        """The cheapest answers only: "move b away first". The dearer ones add detours (and
        pick up a third block at the end, as PDDLStream's 2-D blocked showed); the plain
        rounds list those in their turn."""
        q = question(self.problem.domain, self.problem.streams, self.pddl, obstructions,
                     any_of=any_of) if any_of else question(
            self.problem.domain, self.problem.streams, self.pddl, obstructions)
        rep = self._ask(q.problem, TARGETED_K, TARGETED_MAX_ASK, domain=q.domain, streams=q.streams,
                        cheapest_only=True)
        front, _ = _cheapest([rename(sk, q.renames) for sk in rep.skeletons])
        return self._new(front)

    @property
    def planner_calls(self) -> int:
        return sum(r.planner_calls for r in self.reports)

    @property
    def seen(self) -> int:
        return len(self._seen)
