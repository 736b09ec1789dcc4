"""Derived goal atoms the optimistic facts pin to one grounding, as plain facts for K*.

A goal `(On box0 red)` over the axiom `(On ?o ?s) <- (exists (?p) (and (Supported ?o ?p ?s)
(AtPose ?o ?p)))` is one fluent fact in disguise when the optimistic problem has a single ?p
with `(Supported box0 ?p red)`: the goal is `(AtPose box0 #p3)` there. Any axiom rules out
LM-cut, and blind search does not reach a plan of 80 actions (sorting 20 boxes: no answer in
60 s), so such goal atoms are rewritten before the planner sees them. Only the planner's
copy changes: the builder checks every plan against the goal as written.

Domain-independent: an atom is rewritten when its predicate has exactly one axiom whose
body is a conjunction (under an optional exists) of positive atoms, none derived, and the
static ones (no action changes them) match the optimistic facts in exactly one way.
"""
from __future__ import annotations

from dataclasses import replace

from treetamp.lang.ast import And, Atom, Axiom, Domain, Exists, Formula, Literal, Problem, subeffects
from treetamp.lang.semantics import FactIndex, match


def plain_goal(domain: Domain, problem: Problem) -> Problem:
    """`problem` (the optimistic one: its init holds every certified fact) with each goal atom
    that reads as one grounding of fluent facts replaced by them; unchanged when none does."""
    parts = problem.goal.parts if isinstance(problem.goal, And) else (problem.goal,)
    axioms: dict[str, list[Axiom]] = {}
    for ax in domain.axioms:
        axioms.setdefault(ax.head.predicate, []).append(ax)
    if not any(isinstance(p, Atom) and p.predicate in axioms for p in parts):
        return problem
    changed = {e.atom.predicate for a in domain.actions for e in subeffects(a.effects)
               if isinstance(e, Literal)}
    facts = FactIndex((a.predicate,) + a.args for a in problem.init)
    out: list[Formula] = []
    for part in parts:
        got = _ground(part, axioms, changed, facts) if isinstance(part, Atom) else None
        out.extend(got if got is not None else (part,))
    if out == list(parts):
        return problem
    return replace(problem, goal=And(tuple(dict.fromkeys(out))))


def _ground(atom: Atom, axioms: dict[str, list[Axiom]], changed: set[str],
            facts: FactIndex) -> list[Atom] | None:
    """The fluent atoms `atom` amounts to, or None when it does not amount to one grounding."""
    cands = axioms.get(atom.predicate)
    if not cands or len(cands) != 1:
        return None
    ax = cands[0]
    body = ax.body.body if isinstance(ax.body, Exists) else ax.body
    atoms = body.parts if isinstance(body, And) else (body,)
    if not all(isinstance(a, Atom) and a.predicate not in axioms and a.predicate != "="
               for a in atoms):
        return None
    subst = {p.name: v for p, v in zip(ax.params, atom.args)}
    static = [a for a in atoms if a.predicate not in changed]
    fluent = [a for a in atoms if a.predicate in changed]
    if not fluent:
        return None
    found = []
    for s in match(static, facts, subst):
        found.append(s)
        if len(found) > 1:
            return None
    if len(found) != 1:
        return None
    s = found[0]
    grounded = [Atom(a.predicate, tuple(s.get(x, x) for x in a.args)) for a in fluent]
    if any(x.startswith("?") for a in grounded for x in a.args):
        return None       # a variable only fluent atoms bind: more than one grounding
    return grounded
