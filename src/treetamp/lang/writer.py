"""Write parsed domains and problems back out as PDDL that Fast Downward-based planners accept."""
from __future__ import annotations

import math
import re
from typing import Iterable, Mapping

from treetamp.lang.ast import (And, Atom, Domain, Exists, Forall, ForallEffect, Formula, FuncTerm,
                               Imply, Increase, Literal, Not, Or, Param, Problem, When)

_PLAIN = re.compile(r"^[a-z][a-z0-9_\-]*$")


class NameMap:
    """A bijection between our names (`#q0`, `@sink`) and plain PDDL identifiers."""

    def __init__(self) -> None:
        self.out: dict[str, str] = {}
        self.back: dict[str, str] = {}

    def __call__(self, name: str) -> str:
        if name.startswith("?") or name in ("=", "object"):
            return name
        if name in self.out:
            return self.out[name]
        base = name if _PLAIN.match(name) else "n-" + re.sub(r"[^a-z0-9_\-]", "_", name.lower())
        ident, i = base, 1
        while ident in self.back:
            ident, i = f"{base}-{i}", i + 1
        self.out[name], self.back[ident] = ident, name
        return ident

    def reverse(self, ident: str) -> str:
        return self.back.get(ident.lower(), ident.lower())


def _params(params: Iterable[Param], n: NameMap, typed: bool) -> str:
    return " ".join(f"{n(p.name)} - {p.type}" if typed else n(p.name) for p in params)


def formula_text(f: Formula, n: NameMap, typed: bool) -> str:
    if isinstance(f, Atom):
        return "(" + " ".join([n(f.predicate)] + [n(a) for a in f.args]) + ")"
    if isinstance(f, Not):
        return f"(not {formula_text(f.arg, n, typed)})"
    if isinstance(f, (And, Or)):
        word = "and" if isinstance(f, And) else "or"
        return f"({word} " + " ".join(formula_text(p, n, typed) for p in f.parts) + ")"
    if isinstance(f, Imply):
        return f"(imply {formula_text(f.condition, n, typed)} {formula_text(f.consequence, n, typed)})"
    if isinstance(f, (Exists, Forall)):
        word = "exists" if isinstance(f, Exists) else "forall"
        return f"({word} ({_params(f.params, n, typed)}) {formula_text(f.body, n, typed)})"
    raise TypeError(f)


def _effect_text(e, n: NameMap, typed: bool, cost_of) -> str:
    if isinstance(e, Literal):
        text = formula_text(e.atom, n, typed)
        return text if e.positive else f"(not {text})"
    if isinstance(e, When):
        inner = " ".join(_effect_text(x, n, typed, cost_of) for x in e.effects)
        return f"(when {formula_text(e.condition, n, typed)} (and {inner}))"
    if isinstance(e, ForallEffect):
        inner = " ".join(_effect_text(x, n, typed, cost_of) for x in e.effects)
        return f"(forall ({_params(e.params, n, typed)}) (and {inner}))"
    if isinstance(e, Increase):
        return f"(increase (total-cost) {cost_of(e.amount)})"
    raise TypeError(e)


def integer_cost(amount: float | FuncTerm, constant_values: Mapping[str, float],
                 optimistic: float = 1.0) -> int:
    """Costs the planner can take: numbers as they are, zero-argument functions from the
    problem's init, any other function term at its optimistic value (rounded up)."""
    if isinstance(amount, FuncTerm):
        amount = constant_values.get(amount.name, optimistic) if not amount.args else optimistic
    return max(0, math.ceil(amount - 1e-9))


def domain_to_pddl(domain: Domain, names: NameMap | None = None,
                   constant_values: Mapping[str, float] | None = None) -> str:
    n = names or NameMap()
    typed = bool(domain.types)
    values = constant_values or {}
    costs = any(isinstance(e, Increase) for a in domain.actions for e in a.effects)
    reqs = set(domain.requirements) | {":strips"}
    if typed:
        reqs.add(":typing")
    if domain.axioms:
        reqs.add(":derived-predicates")
    reqs |= {":negative-preconditions", ":equality", ":disjunctive-preconditions",
             ":existential-preconditions", ":universal-preconditions", ":conditional-effects"}
    reqs.discard(":numeric-fluents")
    reqs.discard(":adl")
    if costs:
        reqs.add(":action-costs")
    else:
        reqs.discard(":action-costs")
    out = [f"(define (domain {n(domain.name)})", f"  (:requirements {' '.join(sorted(reqs))})"]
    if typed:
        out.append("  (:types " + " ".join(f"{t} - {p}" for t, p in domain.types.items()) + ")")
    if domain.constants:
        out.append(f"  (:constants {_params(domain.constants, n, typed)})")
    preds = " ".join(f"({n(p)} {_params(ps, n, typed)})".replace(" )", ")")
                     for p, ps in domain.predicates.items())
    out.append(f"  (:predicates {preds})")
    if costs:
        out.append("  (:functions (total-cost) - number)")
    cost_of = lambda amount: str(integer_cost(amount, values))  # noqa: E731
    for a in domain.actions:
        effects = " ".join(_effect_text(e, n, typed, cost_of) for e in a.effects)
        out.append(f"  (:action {n(a.name)}\n    :parameters ({_params(a.params, n, typed)})"
                   f"\n    :precondition {formula_text(a.precondition, n, typed)}"
                   f"\n    :effect (and {effects}))")
    for ax in domain.axioms:
        head = f"({n(ax.head.predicate)} {_params(ax.params, n, typed)})".replace(" )", ")")
        out.append(f"  (:derived {head} {formula_text(ax.body, n, typed)})")
    out.append(")")
    return "\n".join(out) + "\n"


def problem_to_pddl(problem: Problem, domain: Domain, names: NameMap | None = None) -> str:
    n = names or NameMap()
    typed = bool(domain.types)
    costs = any(isinstance(e, Increase) for a in domain.actions for e in a.effects)
    facts = " ".join(formula_text(f, n, typed) for f in problem.init)
    out = [f"(define (problem {n(problem.name)})", f"  (:domain {n(domain.name)})",
           f"  (:objects {_params(problem.objects, n, typed)})",
           f"  (:init {facts}{' (= (total-cost) 0)' if costs else ''})",
           f"  (:goal {formula_text(problem.goal, n, typed)})"]
    if costs:
        out.append("  (:metric minimize (total-cost))")
    out.append(")")
    return "\n".join(out) + "\n"
