"""Removable actions: what a plan does that the goal does not need.

An action is removable when the plan without it, and without the actions that then cannot
run (what depends on it), still reaches the goal (issue 20: PDDLStream's 2-D `blocked` had
plans that end by picking up a block no goal names). Checked symbolically on the bound
skeleton, the way the planner sees it:
- the initial facts, and the facts the plan's stream steps certified, hold as they did;
  but a fact certified by a stream with `:fluents` (the robot's IK, given where the boxes
  stand) holds only while those fluents are as they were when it ran: moving one box less
  invalidates the grasps computed around it;
- motions join up: dropping the pick of block C leaves "move to C, move home", which this
  check reads as one "move home" (two adjacent actions of one schema whose deleted and
  added facts chain, such as `(AtConf r q1)` -> `(AtConf r q2)`; its free arguments, the
  trajectory, are new values a stream could make, as the planner assumes).
Nothing here imports a simulator: it is advice about a plan, never a replay of it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from treetamp.lang.ast import (Action, Atom, Domain, Literal, Param, Problem, StreamFile, subeffects,
                               subformulas)
from treetamp.lang.semantics import FactIndex, Objects, derive, fact, holds, positive_atoms, successor
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

FRESH = "#removable-fresh"


@dataclass(frozen=True)
class _Link:
    """How a schema moves something: the parameter it deletes a fact with and the one it
    adds the same predicate with, at the same argument position."""

    src: int
    dst: int


class Removal:
    """One plan, replayed with some of its actions left out."""

    def __init__(self, domain: Domain, streams: StreamFile | None, problem: Problem,
                 skeleton: Skeleton, extra_init: Iterable[Atom] = ()) -> None:
        self.domain = domain
        self.actions = list(skeleton.actions)
        self.goal = problem.goal
        fluent = {e.atom.predicate for a in domain.actions for e in subeffects(a.effects)
                  if isinstance(e, Literal)}
        self.fluent = frozenset(fluent)
        init = [fact(a) for a in tuple(problem.init) + tuple(extra_init)]
        self.init = frozenset(f for f in init if f[0] in fluent)
        static = {f for f in init if f[0] not in fluent}
        placeholders = {x for op in skeleton.operators
                        for x in (op.inputs + op.outputs if isinstance(op, StreamStep) else op.args)
                        if x.startswith("#")}
        self.objects = Objects(domain.constants + problem.objects
                               + tuple(Param(x) for x in sorted(placeholders | {FRESH})), domain.types)
        # Facts of streams with fluents: (fact, predicates read, what they were then).
        self.conditional: list[tuple[tuple, frozenset, frozenset]] = []
        state = set(self.init)
        for op in skeleton.operators:
            if isinstance(op, ActionStep):
                nxt = successor(domain, op.action, op.args, FactIndex(state | static), self.objects)
                state = {f for f in nxt.all() if f[0] in self.fluent}
                continue
            if op.negated:
                continue
            reads = frozenset(streams.stream(op.stream).fluents) if streams is not None and \
                _has(streams, op.stream) else frozenset()
            for f in op.certified:
                if reads:
                    self.conditional.append((f, reads, frozenset(g for g in state if g[0] in reads)))
                else:
                    static.add(f)
        self.static = frozenset(static)
        # The static facts indexed once; a state's index is a copy sharing their sets
        # (FactIndex.copy): rebuilding it per state was most of `reduce` on sorting 20.
        self._static = FactIndex(self.static)
        self._links = {a.name: _links(a) for a in domain.actions}
        heads = {ax.head.predicate for ax in domain.axioms}
        self._reads_derived = {a.name: any(isinstance(x, Atom) and x.predicate in heads
                                           for x in subformulas(a.precondition))
                               for a in domain.actions}
        self._memo: dict = {}
        self._before: list[frozenset] | None = None    # the plan's states, once replayed

    # -- replay --------------------------------------------------------------------------
    def _facts(self, state: frozenset, assumed: Sequence[tuple] = (), derived: bool = True) -> FactIndex:
        """The facts true in `state` (derived ones too, where asked); one per state: the
        replays of one plan share most of their states."""
        key = (state, tuple(assumed), derived)
        got = self._memo.get(key)
        if got is None:
            got = self._with(state)
            for f in assumed:
                got.add(f)
            seen: dict[frozenset, frozenset] = {}     # one pass over the state per reads-set
            for f, reads, then in self.conditional:
                now = seen.get(reads)
                if now is None:
                    now = seen[reads] = frozenset(g for g in state if g[0] in reads)
                if now == then:
                    got.add(f)
            if derived:
                got = derive(self.domain.axioms, got, self.objects)
            self._memo[key] = got
        return got

    def _applicable(self, step: ActionStep, state: frozenset) -> bool:
        act = self.domain.action(step.action)
        subst = dict(zip((p.name for p in act.params), step.args))
        assumed = [fact(a, subst) for a in positive_atoms(act.precondition)
                   if FRESH in fact(a, subst)]
        return holds(act.precondition, self._facts(state, assumed, self._reads_derived[act.name]),
                     self.objects, subst)

    def _with(self, state: frozenset) -> FactIndex:
        got = self._static.copy()
        for f in state:
            got.add(f)
        return got

    def _apply(self, step: ActionStep, state: frozenset) -> frozenset:
        nxt = successor(self.domain, step.action, step.args, self._with(state), self.objects)
        return frozenset(f for p in self.fluent for f in nxt.by_pred.get(p, ()))

    def reaches(self, steps: Sequence[ActionStep]) -> bool:
        state = self.init
        states = [state]
        for step in steps:
            if not self._applicable(step, state):
                return False
            state = self._apply(step, state)
            states.append(state)
        if steps is self.actions:
            self._before = states              # the plan's own states: prefixes of the drops
        return holds(self.goal, self._facts(state), self.objects, {})

    def without(self, i: int) -> tuple[int, ...] | None:
        """The actions that go with action i (i included) if the goal is still reached
        without them; None if it is not."""
        kept: list[tuple[ActionStep, frozenset, int]] = []      # (step, state before, index)
        dropped = [i]
        before = self._before
        start = i if before is not None else 0
        if before is not None:
            kept = [(self.actions[j], before[j], j) for j in range(i)]
        state = before[i] if before is not None else self.init
        for j, step in enumerate(self.actions[start:], start):
            if j == i:
                continue
            if self._applicable(step, state):
                kept.append((step, state, j))
                state = self._apply(step, state)
                continue
            joined = self._join(kept[-1][0], step) if kept else None
            if joined is not None and self._applicable(joined, kept[-1][1]):
                before = kept[-1][1]
                kept[-1] = (joined, before, kept[-1][2])
                state = self._apply(joined, before)
                continue
            dropped.append(j)
        if not holds(self.goal, self._facts(state), self.objects, {}):
            return None
        return tuple(sorted(dropped))

    def _join(self, a: ActionStep, b: ActionStep) -> ActionStep | None:
        """a then b as one action of their schema, if their links chain (b starts where a
        ends); the arguments no link names are fresh values."""
        links = self._links.get(a.action)
        if a.action != b.action or not links:
            return None
        if any(b.args[lk.src] != a.args[lk.dst] for lk in links):
            return None
        linked = {lk.src for lk in links} | {lk.dst for lk in links}
        act = self.domain.action(a.action)
        shared = _shared(act, linked)
        if any(a.args[k] != b.args[k] for k in shared):
            return None
        args = list(a.args)
        for lk in links:
            args[lk.dst] = b.args[lk.dst]
        for k in range(len(args)):
            if k not in linked and k not in shared:
                args[k] = FRESH
        return ActionStep(a.action, tuple(args))


def removable(domain: Domain, streams: StreamFile | None, problem: Problem, skeleton: Skeleton,
              extra_init: Iterable[Atom] = ()) -> list[tuple[int, ...]]:
    """Each set of actions (indices into skeleton.actions) that can go, the goal still
    reached: one per action that can, with what depends on it; [] for a plan that needs
    every action (or that this check cannot replay)."""
    r = Removal(domain, streams, problem, skeleton, extra_init)
    return _sets(r) if r.reaches(r.actions) else []


def count_removable(sets: list[tuple[int, ...]], skeleton: Skeleton, domain: Domain) -> int:
    """How many actions the sets leave out, joined motions not counted as left out."""
    motions = {a.name for a in domain.actions if _links(a)}
    return len({i for s in sets for i in s if skeleton.actions[i].action not in motions})


def _links(action: Action) -> tuple[_Link, ...]:
    """(deleted parameter, added parameter) pairs: `(not (AtConf ?r ?q1))` with
    `(AtConf ?r ?q2)` links ?q1 -> ?q2 (positions among the action's parameters)."""
    index = {p.name: k for k, p in enumerate(action.params)}
    lits = [e for e in action.effects if isinstance(e, Literal)]
    out = []
    for d in lits:
        if d.positive:
            continue
        for a in lits:
            if not a.positive or a.atom.predicate != d.atom.predicate or len(a.atom.args) != len(d.atom.args):
                continue
            diff = [(x, y) for x, y in zip(d.atom.args, a.atom.args) if x != y]
            if len(diff) == 1 and diff[0][0] in index and diff[0][1] in index:
                out.append(_Link(index[diff[0][0]], index[diff[0][1]]))
    return tuple(dict.fromkeys(out))


def _shared(action: Action, linked: set[int]) -> set[int]:
    """Parameters (not linked) that the linked facts also name: the robot `?r` of
    `(AtConf ?r ?q)`. Two motions join only when these agree."""
    index = {p.name: k for k, p in enumerate(action.params)}
    out = set()
    for e in action.effects:
        if isinstance(e, Literal):
            names = [index[x] for x in e.atom.args if x in index]
            if set(names) & linked:
                out |= set(names) - linked
    return out


def _has(streams: StreamFile, name: str) -> bool:
    return any(s.name == name for s in streams.streams)


def reduce(domain: Domain, streams: StreamFile | None, problem: Problem, skeleton: Skeleton,
           extra_init: Iterable[Atom] = ()) -> tuple[tuple[int, ...], int, int]:
    """(the actions to keep, how many removable actions were found, how many of them the
    kept actions still hold). Removable sets that go without joining motions are left out,
    one after another while the goal is still reached; the counts are count_removable's."""
    r = Removal(domain, streams, problem, skeleton, extra_init)
    keep = list(range(len(r.actions)))
    if not r.reaches(r.actions):
        return tuple(keep), 0, 0
    sets = _sets(r)
    left = []
    for s in sets:
        trial = [k for k in keep if k not in s]
        if len(trial) < len(keep) and r.reaches([r.actions[k] for k in trial]):
            keep = trial
        else:
            left.append(s)
    return tuple(keep), count_removable(sets, skeleton, domain), count_removable(left, skeleton, domain)


def _sets(r: Removal) -> list[tuple[int, ...]]:
    sets: list[tuple[int, ...]] = []
    covered: set[int] = set()
    for i in range(len(r.actions)):
        if i not in covered and (got := r.without(i)) is not None:
            sets.append(got)
            covered |= set(got)
    return sets
