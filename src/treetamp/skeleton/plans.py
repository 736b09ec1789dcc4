"""From planner plans to skeletons: replay, drop bad plans, back-chain the stream plan, canonicalise."""
from __future__ import annotations

from dataclasses import dataclass

from treetamp.lang.ast import (And, Atom, Domain, Exists, Forall, Formula, Imply, Literal, Not, Or,
                               Problem, StreamFile, subeffects)
from treetamp.lang.semantics import (Fact, FactIndex, Objects, assignments, basic_facts, derive,
                                     fact, holds, positive_atoms, relevant, successor)
from treetamp.skeleton.instantiate import Instance, Optimistic
from treetamp.skeleton.types import ActionStep, Skeleton, Step, StreamStep, is_placeholder


@dataclass(frozen=True)
class Rejected:
    reason: str       # "loop", "early-goal", "inapplicable", "duplicate"


def support(f: Formula, facts: FactIndex, objects: Objects, subst: dict[str, str],
            axioms: dict[str, list]) -> list[Fact] | None:
    """Ground facts that make `f` true in `facts` (None if it is false): what to back-chain on."""
    if isinstance(f, Atom):
        if f.predicate == "=":
            return [] if holds(f, facts, objects, subst) else None
        g = fact(f, subst)
        if g not in facts:
            return None
        for ax in axioms.get(f.predicate, ()):
            s = dict(zip((p.name for p in ax.params), g[1:]))
            inner = support(ax.body, facts, objects, s, axioms)
            if inner is not None:
                return [g] + inner
        return [g]
    if isinstance(f, Not):
        return refute(f.arg, facts, objects, subst, axioms)
    if isinstance(f, And):
        out: list[Fact] = []
        for p in f.parts:
            s = support(p, facts, objects, subst, axioms)
            if s is None:
                return None
            out += s
        return out
    if isinstance(f, Or):
        for p in f.parts:
            s = support(p, facts, objects, subst, axioms)
            if s is not None:
                return s
        return None
    if isinstance(f, Imply):
        if not holds(f.condition, facts, objects, subst):
            return []
        return support(And((f.condition, f.consequence)), facts, objects, subst, axioms)
    if isinstance(f, Exists):
        for s in assignments(f.params, objects, subst):
            got = support(f.body, facts, objects, s, axioms)
            if got is not None:
                return got
        return None
    if isinstance(f, Forall):
        # Only the assignments that meet an implication's condition need support: PDDLStream's
        # `(forall (?b2 ?p2) (imply (AtPose ?b2 ?p2) (CFree ?b ?p ?b2 ?p2)))` asks one CFree
        # test per box where it stands.
        seeds = positive_atoms(f.body.condition) if isinstance(f.body, Imply) else []
        out = []
        for s in relevant(f.params, seeds, facts, objects, subst):
            got = support(f.body, facts, objects, s, axioms)
            if got is None:
                return None
            out += got
        return out
    raise TypeError(f)


def refute(f: Formula, facts: FactIndex, objects: Objects, subst: dict[str, str],
           axioms: dict[str, list]) -> list[Fact] | None:
    """Ground facts whose truth keeps `f` false (None if `f` holds): `support` of `(not f)`.

    A negated derived predicate built from tests (PDDLStream's `(not (UnsafePose ?b ?p))`,
    UnsafePose existing when some box's pose is not CFree) is refuted by the CFree facts of
    the boxes where they stand: those tests become steps of the operator plan.
    """
    if isinstance(f, Atom):
        if f.predicate == "=":
            return [] if not holds(f, facts, objects, subst) else None
        g = fact(f, subst)
        if g in facts:
            return None
        out: list[Fact] = []
        for ax in axioms.get(f.predicate, ()):
            s = dict(zip((p.name for p in ax.params), g[1:]))
            got = refute(ax.body, facts, objects, s, axioms)
            if got is None:
                return None
            out += got
        return out
    if isinstance(f, Not):
        return support(f.arg, facts, objects, subst, axioms)
    if isinstance(f, And):
        best = None
        for p in f.parts:
            got = refute(p, facts, objects, subst, axioms)
            if got is not None and (best is None or len(got) < len(best)):
                best = got
                if not got:
                    break
        return best
    if isinstance(f, Or):
        out = []
        for p in f.parts:
            got = refute(p, facts, objects, subst, axioms)
            if got is None:
                return None
            out += got
        return out
    if isinstance(f, Imply):
        cond = support(f.condition, facts, objects, subst, axioms)
        cons = refute(f.consequence, facts, objects, subst, axioms) if cond is not None else None
        return None if cons is None else cond + cons
    if isinstance(f, Exists):
        out = []
        for s in relevant(f.params, positive_atoms(f.body), facts, objects, subst):
            got = refute(f.body, facts, objects, s, axioms)
            if got is None:
                return None
            out += got
        return out
    if isinstance(f, Forall):
        for s in assignments(f.params, objects, subst):
            got = refute(f.body, facts, objects, s, axioms)
            if got is not None:
                return got
        return None
    raise TypeError(f)


def negated_tests(f: Formula, stream_predicates: set[str], subst: dict[str, str], positive=True
                  ) -> list[Fact]:
    """Stream `:predicate` atoms a precondition needs false: each becomes a test step."""
    if isinstance(f, Atom):
        return [fact(f, subst)] if not positive and f.predicate in stream_predicates else []
    if isinstance(f, Not):
        return negated_tests(f.arg, stream_predicates, subst, not positive)
    if isinstance(f, (And, Or)):
        return [t for p in f.parts for t in negated_tests(p, stream_predicates, subst, positive)]
    return []


class SkeletonBuilder:
    """Turns ground plans over optimistic objects into distinct, loopless skeletons."""

    def __init__(self, domain: Domain, streams: StreamFile, problem: Problem, opt: Optimistic,
                 early_goal: Formula | None = None, early_facts: tuple[Fact, ...] = ()):
        """`early_goal`: what "the goal holds before the last step" means (default: the goal);
        `early_facts`: static facts it reads besides the optimistic state (see
        goalform.real_reading)."""
        self.domain, self.streams, self.problem, self.opt = domain, streams, problem, opt
        self.early_goal = problem.goal if early_goal is None else early_goal
        self.early_facts = tuple(early_facts)
        self.objects = Objects(domain.constants + problem.objects + tuple(opt.placeholders), domain.types)
        self.init = FactIndex(fact(a) for a in problem.init)
        self.real = set(self.init.all())
        self.axioms: dict[str, list] = {}
        for ax in domain.axioms:
            self.axioms.setdefault(ax.head.predicate, []).append(ax)
        self.stream_predicates = {p.head.predicate for p in streams.predicates}
        self.seen: set[tuple[str, ...]] = set()
        self.replay_cache: dict[tuple, object] = {}

    def build(self, actions: list[tuple[str, ...]], cost: float, index: int) -> Skeleton | Rejected:
        steps = [ActionStep(a[0], tuple(a[1:])) for a in actions]
        replay = self._replay(steps)
        if isinstance(replay, Rejected):
            return replay
        operators: list[Step] = []
        placed: set[Instance] = set()
        for step, closed in zip(steps, replay):
            act = self.domain.action(step.action)
            subst = dict(zip((p.name for p in act.params), step.args))
            used = support(act.precondition, closed, self.objects, subst, self.axioms)
            if used is None:
                return Rejected("inapplicable")
            for f in used:
                self._place(f, operators, placed)
            for t in negated_tests(act.precondition, self.stream_predicates, subst):
                operators.append(StreamStep(t[0], t[1:], (), negated=True))
            operators.append(step)
        goal = support(self.problem.goal, replay[-1], self.objects, {}, self.axioms)
        if goal is None:
            return Rejected("inapplicable")
        for f in goal:            # goal facts certified by streams come after the last action
            self._place(f, operators, placed)
        skel = canonical(steps, operators, cost, index)
        key = tuple(map(str, skel.operators))
        if key in self.seen:
            return Rejected("duplicate")
        self.seen.add(key)
        return skel

    def _replay(self, steps: list[ActionStep]) -> list[FactIndex] | Rejected:
        """The closed state before each step and after the last; cheap checks before back-chaining.

        Most of what K* returns past the first plans are loops, so they are rejected here.
        """
        # K*'s plans share long prefixes: the states after a prefix are computed once
        # (self.replay_cache outlives one planner call of the doubling loop).
        cache = self.replay_cache
        root = cache.get(())
        if root is None:
            state0 = FactIndex(self.opt.facts.all() | set(self.early_facts))
            root = cache[()] = (state0, basic_facts(state0, self.domain, self._fluent()))
        state, key = root
        visited = {key}
        closed_states: list[FactIndex] = []
        for i, step in enumerate(steps):
            closed = self._closed(tuple(steps[:i]), state)
            if holds(self.early_goal, closed, self.objects, {}):
                return Rejected("early-goal")
            act = self.domain.action(step.action)
            if not holds(act.precondition, closed, self.objects,
                         dict(zip((p.name for p in act.params), step.args))):
                return Rejected("inapplicable")
            closed_states.append(closed)
            prefix = tuple(steps[:i + 1])
            got = cache.get(prefix)
            if got is None:
                nxt = successor(self.domain, step.action, step.args, state, self.objects)
                got = cache[prefix] = (nxt, basic_facts(nxt, self.domain, self._fluent()))
            state, key = got
            if key in visited:
                return Rejected("loop")
            visited.add(key)
        closed_states.append(self._closed(tuple(steps), state))
        return closed_states

    def _closed(self, prefix: tuple, state: FactIndex) -> FactIndex:
        key = ("closed",) + prefix
        got = self.replay_cache.get(key)
        if got is None:
            # States of one replay differ only in what actions change and what is derived:
            # an axiom's heads are reused while the fluent facts it reads stay the same.
            memo = self.replay_cache.setdefault(("derive-memo",), {})
            got = self.replay_cache[key] = derive(self.domain.axioms, state, self.objects,
                                                  memo, self._fluent())
        return got

    def _fluent(self) -> frozenset[str]:
        got = self.replay_cache.get(("fluent",))
        if got is None:
            got = frozenset({e.atom.predicate for a in self.domain.actions
                             for e in subeffects(a.effects) if isinstance(e, Literal)}
                            | {ax.head.predicate for ax in self.domain.axioms})
            self.replay_cache[("fluent",)] = got
        return got

    def _place(self, f: Fact, out: list[Step], placed: set[Instance]) -> None:
        """Put the instance certifying `f`, after everything it depends on, at the end of `out`."""
        if f in self.real:
            return
        cands = self.opt.certifiers.get(f)
        if not cands:
            return        # a derived or fluent fact: it comes from actions, not streams
        inst = min(cands, key=lambda c: c.level)
        if inst in placed:
            return
        for ph in inst.inputs:
            if is_placeholder(ph) and ph in self.opt.producer:
                prod = self.opt.producer[ph]
                for g in prod.certified:
                    self._place(g, out, placed)
        for g in self._domain_facts(inst):
            self._place(g, out, placed)
        if inst in placed:
            return
        placed.add(inst)
        if not inst.is_rule:
            out.append(StreamStep(inst.stream, inst.inputs, inst.outputs, inst.certified))

    def _domain_facts(self, inst: Instance) -> list[Fact]:
        if inst.is_rule:
            rule = self.streams.rules[int(inst.stream[4:])]
            inputs, dom = rule.inputs, rule.domain
        else:
            s = self.streams.stream(inst.stream)
            inputs, dom = s.inputs, s.domain
        subst = dict(zip(inputs, inst.inputs))
        return [fact(a, subst) for a in dom]


def canonical(actions: list[ActionStep], operators: list[Step], cost: float, index: int) -> Skeleton:
    """Rename placeholders by first appearance in the operator plan: #q0, #q1, #g0, ..."""
    names: dict[str, str] = {}
    counts: dict[str, int] = {}

    def ren(x: str) -> str:
        if not is_placeholder(x):
            return x
        if x not in names:
            prefix = x[1:].rstrip("0123456789") or "x"
            names[x] = f"#{prefix}{counts.get(prefix, 0)}"
            counts[prefix] = counts.get(prefix, 0) + 1
        return names[x]

    ops: list[Step] = []
    for s in operators:
        if isinstance(s, StreamStep):
            ins = tuple(ren(a) for a in s.inputs)
            outs = tuple(ren(a) for a in s.outputs)
            cert = tuple(tuple(ren(a) for a in f) for f in s.certified)
            ops.append(StreamStep(s.stream, ins, outs, cert, s.negated))
        else:
            ops.append(ActionStep(s.action, tuple(ren(a) for a in s.args)))
    acts = tuple(ActionStep(a.action, tuple(ren(x) for x in a.args)) for a in actions)
    return Skeleton(acts, tuple(ops), cost, index)
