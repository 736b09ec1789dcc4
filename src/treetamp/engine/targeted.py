"""A targeted question to K*: the problem whose plans undo the facts in the way, in time.

Given obstructions (search/blame.py: an initial fluent fact F in the way of a failed step,
and the action A that step was for), the question is the same problem with
- the instances of A with the obstruction's subject (its real arguments, e.g. `place` of
  block `a`) split off: a copy `A@after-k` requires every F of that group false when it is
  applied, and A itself refuses those instances. Only b away *at* A helps: "pick up b after
  placing a" satisfies the goal above but not the failed step (PDDLStream's `cook`: with
  `GOAL and (not F)` every answer picked the block on the table up last and held it), nor
  does "pick b up and set it down where it was" before A. A goal that itself says F (move
  a blocker away and put it back) is no contradiction: F is false at A, true at the end.
- an obstruction without an action (a failed goal test) asks for the goal and (not F),
  or, where the goal says F, for a fresh fluent `(treetamp-undone-P x...)` that every
  delete of `(P x...)` adds: "F was undone at some point". Only then, since it marks
  every delete of P and so hides loops from the skeleton builder.

The split is written without equality or domain constants, so the planner's heuristic and
Fast Downward's grounding are unchanged in kind: a static fact `(treetamp-subject-k c...)`
marks the subject, `(not (treetamp-subject-k ?x...))` keeps A off it, and `A@after-k` takes
the facts' arguments as extra parameters bound by static `(treetamp-watch-k-j ...)` facts.
`rename` maps the answers' actions back to A with A's own arguments.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

from treetamp.lang.ast import (Action, And, Atom, Domain, ForallEffect, Literal, Not, Param, Problem,
                               StreamFile, When, subformulas)
from treetamp.lang.semantics import fact
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

UNDONE = "treetamp-undone-"
MADE = "treetamp-made-"


@dataclass(frozen=True)
class Question:
    domain: Domain
    streams: StreamFile | None
    problem: Problem
    renames: dict[str, tuple[str, int]]        # split action -> (its action, its arity)


def undone(predicate: str) -> str:
    return UNDONE + predicate


def made(stream: str) -> str:
    return MADE + stream


def _params(n: int, prefix: str = "?x") -> tuple[Param, ...]:
    return tuple(Param(f"{prefix}{i}") for i in range(n))


def _mark(effects: tuple, predicates: set[str]) -> tuple:
    """Each delete of a watched predicate also adds its `treetamp-undone-` fact."""
    out = []
    for e in effects:
        if isinstance(e, Literal):
            out.append(e)
            if not e.positive and e.atom.predicate in predicates:
                out.append(Literal(Atom(undone(e.atom.predicate), e.atom.args), True))
        elif isinstance(e, When):
            out.append(replace(e, effects=_mark(e.effects, predicates)))
        elif isinstance(e, ForallEffect):
            out.append(replace(e, effects=_mark(e.effects, predicates)))
        else:
            out.append(e)
    return tuple(out)


class _Constants:
    """Real objects a split action names, as extra parameters bound by static facts
    `(treetamp-is-k-i OBJECT)` (the domain then needs no constants)."""

    def __init__(self, k: int, predicates: dict, init: list) -> None:
        self.k, self.predicates, self.init = k, predicates, init
        self.params: dict[str, Param] = {}
        self.conds: list[Atom] = []

    def __call__(self, obj: str) -> str:
        if obj not in self.params:
            i = len(self.params)
            pred = f"treetamp-is-{self.k}-{i}"
            self.predicates[pred] = _params(1)
            self.init.append(Atom(pred, (obj,)))
            self.params[obj] = Param(f"?treetamp-c{self.k}-{i}")
            self.conds.append(Atom(pred, (self.params[obj].name,)))
        return self.params[obj].name


def question(domain: Domain, streams: StreamFile | None, pddl: Problem, obstructions: Iterable,
             any_of: bool = False) -> Question:
    """The targeted question for `obstructions` (each with `.fact` and `.before`).

    `any_of`: each action needs only one of its group's facts undone, not all (two boxes
    that each close the target's every side but one: moving either opens a side), written
    as exclusive copies "the j-th is the first one undone"."""
    obs = sorted(set(obstructions), key=lambda o: (o.fact, str(o.before)))
    # Without an action to come before, the fact must be undone by the end: `(not F)`, or,
    # where the goal itself says F (move it away and put it back), "undone at some point".
    loose = list(dict.fromkeys(o.fact for o in obs if o.before is None))
    in_goal = {fact(a) for a in subformulas(pddl.goal) if isinstance(a, Atom)}
    facts = [f for f in loose if tuple(f) in in_goal]
    ends = [Not(Atom(f[0], tuple(f[1:]))) for f in loose if tuple(f) not in in_goal]
    watched = {f[0] for f in facts}
    predicates = dict(domain.predicates)
    for p in sorted(watched):
        arity = len(domain.predicates.get(p, ())) or max(len(f) - 1 for f in facts if f[0] == p)
        predicates[undone(p)] = _params(arity)
    # (its action, arity, the action as the planner sees it)
    # (its action, arity, the action as the planner sees it, the subject a copy is bound to:
    # its fixed (position, object) pairs, or None)
    actions: list[tuple[str, int, Action, tuple | None]] = [
        (a.name, len(a.params), replace(a, effects=_mark(a.effects, watched)), None)
        for a in domain.actions]
    groups: dict = {}
    for o in obs:
        if o.before is not None:
            groups.setdefault(o.before, []).append(o.fact)
    init = list(pddl.init)
    makers: set[str] = set()
    for k, (before, fs) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
        name, fixed, provenance = before
        if streams is None:
            provenance = ()              # no stream file to certify where a value came from
        const = _Constants(k, predicates, init)
        subject = f"treetamp-subject-{k}"
        predicates[subject] = _params(len(fixed))
        init.append(Atom(subject, tuple(obj for _, obj in fixed)))
        split: list[tuple[str, int, Action, tuple | None]] = []
        for orig, arity, a, bound in actions:
            if orig != name or any(i >= arity for i, _ in fixed) or any(
                    isinstance(x, int) and x >= arity for _, xs in provenance for x in xs) or (
                    bound is not None and [i for i, _ in bound] == [i for i, _ in fixed]
                    and bound != fixed):
                # A copy bound to another subject at the same positions never applies to
                # this one: splitting it again multiplied the copies per group (6 targets of
                # clutter: 4^6 picks, and Fast Downward's translator ran past 90 s).
                split.append((orig, arity, a, bound))
                continue
            args = [p.name for p in a.params]
            conds = [Atom(made(st), tuple(args[x] if isinstance(x, int) else const(x) for x in xs))
                     for st, xs in provenance]
            held = [Atom(f[0], tuple(const(x) for x in f[1:])) for f in dict.fromkeys(fs)]
            blocked = [Not(a) for a in held]
            makers |= {st for st, _ in provenance}
            subj = Atom(subject, tuple(args[i] for i, _ in fixed))
            # Exclusive copies, so no instance is planned twice: off the subject, on it but
            # made elsewhere (one copy per condition that fails first), and the split-off
            # one(s): every fact undone, or (any_of) one copy per fact that is the first undone.
            copies = [(Not(subj),)]
            for i, c in enumerate(conds):
                copies.append((subj,) + tuple(conds[:i]) + (Not(c),))
            if any_of and len(held) > 1:
                for j in range(len(held)):
                    copies.append((subj,) + tuple(conds) + tuple(held[:j]) + (blocked[j],))
            else:
                copies.append((subj,) + tuple(conds) + tuple(blocked))
            first_after = len(copies) - (len(held) if any_of and len(held) > 1 else 1)
            for i, extra in enumerate(copies):
                used = {x for e in extra for x in _names(e)}
                cparams = tuple(p for p in const.params.values() if p.name in used)
                cconds = tuple(c for c in const.conds if c.args[0] in used)
                last = i >= first_after
                split.append((orig, arity, replace(
                    a, name=a.name if i == 0 else f"{a.name}@{'after' if last else 'other'}-{k}-{i}",
                    params=a.params + cparams,
                    precondition=And((a.precondition,) + cconds + tuple(extra))),
                    bound if i == 0 else tuple(fixed)))
        actions = split
    goal = And((pddl.goal,) + tuple(ends) + tuple(Atom(undone(f[0]), tuple(f[1:])) for f in facts))
    renames = {a.name: (orig, arity) for orig, arity, a, _ in actions if a.name != orig}
    if makers and streams is not None:
        streams = _certify_made(streams, makers, predicates)
    dom = replace(domain, predicates=predicates, actions=tuple(a for _, _, a, _ in actions))
    return Question(dom, streams, replace(pddl, init=tuple(init), goal=goal), renames)


def _names(f) -> set[str]:
    if isinstance(f, Atom):
        return set(f.args)
    if isinstance(f, Not):
        return _names(f.arg)
    return set()


def _certify_made(streams: StreamFile, makers: set[str], predicates: dict) -> StreamFile:
    """Each stream in `makers` also certifies `(treetamp-made-S inputs... outputs...)`: which
    stream instance made a placeholder, a fact no test can assume optimistically."""
    out = []
    for st in streams.streams:
        if st.name in makers:
            args = tuple(st.inputs) + tuple(st.outputs)
            predicates[made(st.name)] = _params(len(args))
            st = replace(st, certified=tuple(st.certified) + (Atom(made(st.name), args),))
        out.append(st)
    return replace(streams, streams=tuple(out))


def rename(skeleton: Skeleton, renames: dict[str, tuple[str, int]]) -> Skeleton:
    """A skeleton of the question as a skeleton of the problem: split actions renamed back,
    the `treetamp-made-` facts off the stream steps."""
    def back(op):
        if isinstance(op, ActionStep) and op.action in renames:
            name, arity = renames[op.action]
            return ActionStep(name, op.args[:arity])
        if isinstance(op, StreamStep) and any(f[0].startswith(MADE) for f in op.certified):
            return replace(op, certified=tuple(f for f in op.certified if not f[0].startswith(MADE)))
        return op

    return replace(skeleton, actions=tuple(back(a) for a in skeleton.actions),
                   operators=tuple(back(o) for o in skeleton.operators))
