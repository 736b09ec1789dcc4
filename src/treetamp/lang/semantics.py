"""What formulas mean on a set of ground facts: matching, truth, derived predicates, successors.

Used to instantiate streams optimistically, to replay skeletons symbolically (loops,
early goals) and to find which stream certifies which precondition.
"""
from __future__ import annotations

from collections import defaultdict
from functools import lru_cache
from itertools import product
from typing import Iterable, Iterator, Mapping, Sequence

from treetamp.lang.ast import (And, Atom, Axiom, Domain, Exists, Forall, ForallEffect, Formula,
                               Imply, Increase, Literal, Not, Or, Param, When, subformulas)

Fact = tuple[str, ...]           # (predicate, arg1, ...)


class Objects:
    """Objects by type, with subtypes folded in, for quantifiers and typed parameters."""

    def __init__(self, typed: Iterable[Param], types: Mapping[str, str]):
        self.by_type: dict[str, list[str]] = defaultdict(list)
        self.type_of: dict[str, str] = {}
        for p in typed:
            if p.name in self.type_of:
                continue
            self.type_of[p.name] = p.type
            t, seen = p.type, set()
            while t not in seen:
                seen.add(t)
                self.by_type[t].append(p.name)
                if t == "object":
                    break
                t = types.get(t, "object")

    def of(self, type_: str) -> list[str]:
        return self.by_type.get(type_, [])


def fact(atom: Atom, subst: Mapping[str, str] | None = None) -> Fact:
    if subst:
        return (atom.predicate,) + tuple(subst.get(a, a) for a in atom.args)
    return (atom.predicate,) + atom.args


class FactIndex:
    """Facts indexed by predicate, so joins only scan the relevant ones.

    `copy` shares every predicate's set with the original until either writes it: an
    optimistic state holds thousands of stream facts an action never touches, and copying
    them all for each successor was most of a skeleton's replay (nonmonotonic 4: 60 plans,
    3 859 full copies, 2.9 of 9.2 s in skeleton generation)."""

    __slots__ = ("by_pred", "_shared")

    def __init__(self, facts: Iterable[Fact] = ()):
        self.by_pred: dict[str, set[Fact]] = defaultdict(set)
        self._shared: set[str] = set()      # predicates whose set another index holds too
        for f in facts:
            self.by_pred[f[0]].add(f)

    def copy(self) -> FactIndex:
        new = FactIndex.__new__(FactIndex)
        new.by_pred = defaultdict(set, self.by_pred)
        new._shared = set(self.by_pred)
        self._shared = set(self.by_pred)
        return new

    def _own(self, pred: str) -> set[Fact]:
        if pred in self._shared:
            self._shared.discard(pred)
            bucket = self.by_pred[pred] = set(self.by_pred[pred])
            return bucket
        return self.by_pred[pred]

    def add(self, f: Fact) -> bool:
        if f in self.by_pred.get(f[0], ()):
            return False
        self._own(f[0]).add(f)
        return True

    def discard(self, f: Fact) -> None:
        if f in self.by_pred.get(f[0], ()):
            self._own(f[0]).discard(f)

    def __contains__(self, f: Fact) -> bool:
        return f in self.by_pred.get(f[0], ())

    def all(self) -> set[Fact]:
        return {f for b in self.by_pred.values() for f in b}


def match(atoms: Sequence[Atom], facts: FactIndex, subst: dict[str, str] | None = None
          ) -> Iterator[dict[str, str]]:
    """Every extension of `subst` under which all `atoms` are facts (a conjunctive join)."""
    subst = dict(subst or {})
    if not atoms:
        yield subst
        return
    # Join the most constrained atom first: fewest candidate facts.
    first = min(atoms, key=lambda a: len(facts.by_pred.get(a.predicate, ())))
    rest = [a for a in atoms if a is not first]
    if first.predicate == "=":
        a, b = (subst.get(x, x) for x in first.args)
        if a == b and not a.startswith("?"):
            yield from match(rest, facts, subst)
        return
    for f in facts.by_pred.get(first.predicate, ()):
        s, ok = dict(subst), True
        for term, value in zip(first.args, f[1:]):
            bound = s.get(term, term if not term.startswith("?") else None)
            if bound is None:
                s[term] = value
            elif bound != value:
                ok = False
                break
        if ok:
            yield from match(rest, facts, s)


def holds(f: Formula, facts: FactIndex, objects: Objects, subst: Mapping[str, str]) -> bool:
    if isinstance(f, Atom):
        if f.predicate == "=":
            a, b = (subst.get(x, x) for x in f.args)
            return a == b
        return fact(f, subst) in facts
    if isinstance(f, Not):
        return not holds(f.arg, facts, objects, subst)
    if isinstance(f, And):
        return all(holds(p, facts, objects, subst) for p in f.parts)
    if isinstance(f, Or):
        return any(holds(p, facts, objects, subst) for p in f.parts)
    if isinstance(f, Imply):
        return not holds(f.condition, facts, objects, subst) or holds(f.consequence, facts, objects, subst)
    if isinstance(f, Exists):
        return any(holds(f.body, facts, objects, s)
                   for s in relevant(f.params, positive_atoms(f.body), facts, objects, subst))
    if isinstance(f, Forall):
        # Only assignments meeting an implication's condition can make the forall false.
        seeds = positive_atoms(f.body.condition) if isinstance(f.body, Imply) else []
        return all(holds(f.body, facts, objects, s)
                   for s in relevant(f.params, seeds, facts, objects, subst))
    raise TypeError(f"not a formula: {f!r}")


def relevant(params: Sequence[Param], seeds: Sequence[Atom], facts: FactIndex, objects: Objects,
             subst: Mapping[str, str]) -> Iterator[dict[str, str]]:
    """The assignments of `params` under which every seed atom is a fact (all assignments
    when no seed mentions a parameter): what a quantifier needs to look at, found by a join
    instead of the product over all objects."""
    names = {p.name for p in params}
    seeds = [a for a in seeds if set(a.args) & names]
    if not seeds:
        yield from assignments(params, objects, subst)
        return
    seen: set[tuple[str, ...]] = set()
    for m in match(seeds, facts, {k: v for k, v in subst.items() if k not in names}):
        missing = [p for p in params if p.name not in m]
        for full in assignments(missing, objects, m) if missing else [m]:
            key = tuple(full[p.name] for p in params)
            if key not in seen:
                seen.add(key)
                s = dict(subst)
                s.update(zip((p.name for p in params), key))
                yield s


def assignments(params: Sequence[Param], objects: Objects, subst: Mapping[str, str]
                ) -> Iterator[dict[str, str]]:
    for values in product(*(objects.of(p.type) for p in params)):
        s = dict(subst)
        s.update(zip((p.name for p in params), values))
        yield s


def positive_atoms(f: Formula) -> list[Atom]:
    """Atoms every satisfying state must contain: used to seed joins before full checks."""
    if isinstance(f, Atom):
        return [f] if f.predicate != "=" else []
    if isinstance(f, And):
        return [a for p in f.parts for a in positive_atoms(p)]
    if isinstance(f, Exists):
        return positive_atoms(f.body)
    return []


def derive(axioms: Sequence[Axiom], facts: FactIndex, objects: Objects,
           memo: dict | None = None, fluent: frozenset[str] | None = None) -> FactIndex:
    """Close `facts` under the derived predicates (naive fixpoint; bodies assumed stratified).

    With `memo` and `fluent` (the predicates that differ between the states derived with
    this memo; every other fact must be the same in all of them, as in one replay of
    optimistic plans): an axiom's heads are reused for states that agree on the fluent
    facts its body reads (a move leaves every UnsafePose as it was)."""
    if not axioms:
        return facts
    closed = facts.copy()
    order = _layered(tuple(axioms))
    if order is not None:
        # Acyclic: each axiom after those it reads, so one pass reaches the fixpoint.
        for i, ax in enumerate(order):
            if memo is None or fluent is None:
                heads = list(_derivable(ax, closed, objects))
            else:
                key = (i,) + tuple(frozenset(closed.by_pred.get(p, ())) for p in _reads(ax) if p in fluent)
                heads = memo.get(key)
                if heads is None:
                    heads = memo[key] = tuple(_derivable(ax, closed, objects))
            for head in heads:
                closed.add(head)
        return closed
    changed = True
    while changed:
        changed = False
        for ax in axioms:
            # listed first: a recursive axiom would otherwise grow the set it is reading
            for head in list(_derivable(ax, closed, objects)):
                changed |= closed.add(head)
    return closed


@lru_cache(maxsize=4096)
def _reads(ax: Axiom) -> tuple[str, ...]:
    """The predicates an axiom's body reads, sorted."""
    return tuple(sorted({a.predicate for a in subformulas(ax.body) if isinstance(a, Atom)}))


@lru_cache(maxsize=256)     # bounded: every problem's goal guard is a new axiom tuple
def _layered(axioms: tuple) -> tuple | None:
    """The axioms in an order where every derived predicate a body reads is derived
    before it; None when they depend on each other in a cycle (then: iterate to fixpoint)."""
    heads = {ax.head.predicate for ax in axioms}
    reads = {i: {a.predicate for a in subformulas(ax.body) if isinstance(a, Atom)} & heads
             for i, ax in enumerate(axioms)}
    done: set[str] = set()
    order: list = []
    left = list(range(len(axioms)))
    while left:
        ready = [i for i in left if all(r in done for r in reads[i])]
        if not ready:
            return None
        for i in ready:
            order.append(axioms[i])
            left.remove(i)
        # a predicate is done once all its axioms are placed
        placed = {ax.head.predicate for ax in order}
        done = {h for h in placed if all(axioms[i].head.predicate != h for i in left)}
    return tuple(order)


def _derivable(ax: Axiom, facts: FactIndex, objects: Objects) -> Iterator[Fact]:
    body = ax.body.body if isinstance(ax.body, Exists) else ax.body
    seeds = positive_atoms(body)
    head_vars = [p for p in ax.params]
    inner, bound = _unquantified(ax)
    if inner is not None and seeds:
        # `(exists (?o2 ?p2) BODY)`: each join of the seeds binds the quantified variables
        # too, so BODY is checked under that binding; re-deciding the exists from scratch for
        # every join (the old way) was quadratic: pybullet/tamp's UnsafePose over 5 blocks'
        # poses, 0.14 s per replayed state.
        heads: set[Fact] = set()
        for s in match(seeds, facts):
            missing = [p for p in head_vars + bound if p.name not in s]
            for full in assignments(missing, objects, s) if missing else [s]:
                head = fact(ax.head, full)
                if head not in heads and holds(inner, facts, objects, full):
                    heads.add(head)
                    yield head
        return
    for s in match(seeds, facts) if seeds else assignments(head_vars, objects, {}):
        missing = [p for p in head_vars if p.name not in s]
        for full in assignments(missing, objects, s) if missing else [s]:
            if holds(ax.body, facts, objects, full):
                yield fact(ax.head, full)


def _unquantified(ax: Axiom) -> tuple[Formula | None, list[Param]]:
    """An axiom body `(exists (VARS) BODY)` as (BODY, VARS) when VARS do not shadow the head's
    (then "some binding makes BODY true" is the same as the exists); (None, []) otherwise."""
    if not isinstance(ax.body, Exists):
        return None, []
    names = {p.name for p in ax.params}
    if any(p.name in names for p in ax.body.params):
        return None, []
    return ax.body.body, list(ax.body.params)


def applicable(domain: Domain, name: str, args: Sequence[str], facts: FactIndex,
               objects: Objects) -> bool:
    action = domain.action(name)
    subst = dict(zip((p.name for p in action.params), args))
    return holds(action.precondition, derive(domain.axioms, facts, objects), objects, subst)


def successor(domain: Domain, name: str, args: Sequence[str], facts: FactIndex,
              objects: Objects) -> FactIndex:
    """The state after a ground action (deletes before adds, conditions read the old state)."""
    action = domain.action(name)
    subst = dict(zip((p.name for p in action.params), args))
    # Derived facts matter only to conditional effects' conditions.
    conditional = any(isinstance(e, When) or (isinstance(e, ForallEffect) and not is_forall_delete(e))
                      for e in action.effects)
    derived = derive(domain.axioms, facts, objects) if conditional else facts
    adds: list[Fact] = []
    dels: list[Fact] = []
    _collect(action.effects, subst, derived, objects, adds, dels)
    nxt = facts.copy()
    for f in dels:
        nxt.discard(f)
    for f in adds:
        nxt.add(f)
    return nxt


def _collect(effects, subst, facts, objects, adds, dels) -> None:
    for e in effects:
        if isinstance(e, Literal):
            (adds if e.positive else dels).append(fact(e.atom, subst))
        elif isinstance(e, When):
            if holds(e.condition, facts, objects, subst):
                _collect(e.effects, subst, facts, objects, adds, dels)
        elif isinstance(e, ForallEffect) and is_forall_delete(e):
            # `(forall (?x) (not (P ?x)))` deletes what is there: match the facts, do not
            # enumerate every object tuple (n^k of them).
            for lit in e.effects:
                dels.extend(fact(lit.atom, m) for m in match((lit.atom,), facts, dict(subst)))
        elif isinstance(e, ForallEffect):
            for s in assignments(e.params, objects, subst):
                _collect(e.effects, s, facts, objects, adds, dels)
        elif isinstance(e, Increase):
            continue


def is_forall_delete(e: ForallEffect) -> bool:
    """An unconditional universal delete, such as `(forall (?o) (not (Released ?o)))`."""
    return all(isinstance(x, Literal) and not x.positive for x in e.effects)


def basic_facts(facts: FactIndex, domain: Domain, only: Iterable[str] | None = None) -> frozenset[Fact]:
    """The state without derived facts: what identifies a symbolic state for loop checks.

    `only`: just these predicates' facts (the ones actions change, when every state compared
    shares the rest, as the states of one replay do)."""
    derived = {ax.head.predicate for ax in domain.axioms}
    if only is not None:
        return frozenset(f for p in only if p not in derived for f in facts.by_pred.get(p, ()))
    return frozenset(f for f in facts.all() if f[0] not in derived)
