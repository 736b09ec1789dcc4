"""Optimistic instantiation: every stream whose domain holds yields placeholder outputs, in layers."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Collection

from treetamp.lang.ast import (And, Atom, Axiom, Domain, Exists, Forall, Formula, Imply, Literal, Not,
                               Or, Param, Problem, StreamFile, When, action_formulas, subeffects,
                               subformulas)
from treetamp.lang.reader import NotSupported
from treetamp.lang.semantics import Fact, FactIndex, fact, match


SMALL = 2000        # instances an instantiation makes whatever its deadline


@dataclass(frozen=True)
class Instance:
    """One optimistic stream instance: `stream` on real-or-placeholder `inputs`."""

    stream: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    certified: tuple[Fact, ...]
    level: int
    is_rule: bool = False


@dataclass
class Optimistic:
    facts: FactIndex
    instances: list[Instance]
    certifiers: dict[Fact, list[Instance]]       # fact -> the instances that certify it
    producer: dict[str, Instance]                # placeholder -> the instance that made it
    placeholders: list[Param] = field(default_factory=list)
    levels: int = 0


def _output_type(var: str, certified: tuple[Atom, ...], domain: Domain) -> str:
    """Type a placeholder from the declared parameter types of the facts it certifies."""
    for atom in certified:
        decl = domain.predicates.get(atom.predicate)
        if decl and len(decl) == len(atom.args):
            for arg, p in zip(atom.args, decl):
                if arg == var and p.type != "object":
                    return p.type
    return "object"


def instantiate(domain: Domain, streams: StreamFile, problem: Problem, max_levels: int = 8,
                max_instances: int = 20000,
                decided: Collection[tuple[str, tuple[str, ...]]] = (),
                deadline: float | None = None) -> Optimistic:
    """Apply every stream and rule to the facts in layers until nothing new or the bounds.

    `deadline` (time.monotonic()) bounds large instantiations: past it, once SMALL instances
    exist, the layers made so far are kept (the planner sees a smaller problem; the budget
    ends the solve if nothing is left). Small ones always complete, in milliseconds: the
    same text as before, so a cached planner answer is still served with no time left.

    A stream instance is identified by (stream, inputs): it contributes one placeholder per
    output however many layers see it, which keeps the optimistic problem finite. Instances
    in `decided` were evaluated already (tests on real objects): the facts of the true ones
    are in the problem's init, the false ones must not be assumed.
    """
    facts = FactIndex(fact(a) for a in problem.init)
    seen: set[tuple[str, tuple[str, ...]]] = set(decided)
    opt = Optimistic(facts, [], {}, {})
    counters: dict[str, int] = {}
    items = [(s.name, s.inputs, s.domain, s.outputs, s.certified, False) for s in streams.streams]
    items += [(f"rule{i}", r.inputs, r.domain, (), r.certified, True) for i, r in enumerate(streams.rules)]

    def late(n: int) -> bool:
        return deadline is not None and n >= SMALL and time.monotonic() >= deadline

    for level in range(1, max_levels + 1):
        if late(len(opt.instances)):
            break
        snapshot = FactIndex(facts.all())
        new: list[Instance] = []
        for name, inputs, dom, outputs, certified, is_rule in items:
            # match() walks sets, whose order changes with the process's hash seed; sorted,
            # placeholders get the same numbers in every process, so the planner sees the same
            # text (and plancache can reuse answers across processes).
            for args in sorted({tuple(subst[v] for v in inputs)
                                for subst in match(dom, snapshot)}):
                key = (name, args)
                if key in seen:
                    continue
                if len(new) % 512 == 511 and late(len(opt.instances) + len(new)):
                    break
                seen.add(key)
                out_subst = dict(zip(inputs, args))
                outs = []
                for var in outputs:
                    prefix = var.lstrip("?")
                    n = counters.get(prefix, 0)
                    counters[prefix] = n + 1
                    ph = f"#{prefix}{n}"
                    out_subst[var] = ph
                    outs.append(ph)
                    opt.placeholders.append(Param(ph, _output_type(var, certified, domain)))
                cert = tuple(fact(a, out_subst) for a in certified)
                new.append(Instance(name, args, tuple(outs), cert, level, is_rule))
        if not new:
            break
        opt.levels = level
        for inst in new:
            opt.instances.append(inst)
            for ph in inst.outputs:
                opt.producer[ph] = inst
            for f in inst.certified:
                facts.add(f)
                opt.certifiers.setdefault(f, []).append(inst)
        if len(opt.instances) > max_instances:
            break
    return opt


def optimistic_problem(problem: Problem, opt: Optimistic) -> Problem:
    """The problem the top-k planner sees: real objects, placeholders, all certified facts."""
    init = tuple(Atom(f[0], f[1:]) for f in sorted(opt.facts.all()))
    return Problem(problem.name, problem.domain_name, problem.objects + tuple(opt.placeholders),
                   init, problem.numeric_init, problem.goal, problem.metric, problem.file)


def condition_on_fluents(domain: Domain, streams: StreamFile) -> tuple[Domain, StreamFile]:
    """Streams whose :domain names a fluent (a predicate some action changes), as PDDLStream's
    exogenous examples write `(:stream inv-kin :domain (and (Pose ?p) (Observable ?p)) ...)`:
    the stream is instantiated without the fluent atoms, and every precondition that uses a
    fact it certifies also needs them then, in that state (`(Kin ?q ?p)` becomes
    `(and (Kin ?q ?p) (Observable ?p))`). Returns (domain, streams) rewritten so; both
    unchanged when no stream domain names a fluent.

    Facts only stream domains read need no condition: the instance certifying them is
    conditioned through its own facts. Refused (NotSupported) where the rewrite would change
    meaning (for facts actions or axioms read): a fluent atom with a
    variable the certified fact lacks, a certified predicate that other streams or rules also
    give, or one that action effects change. (Initial facts of such a predicate are held to
    the same fluent atoms.)"""
    fluents = {e.atom.predicate for a in domain.actions for e in subeffects(a.effects)
               if isinstance(e, Literal)}
    conditioned = [s for s in streams.streams if any(d.predicate in fluents for d in s.domain)]
    if not conditioned:
        return domain, streams
    # Only facts that actions or axioms read carry the condition; one a stream domain reads
    # (Conf ?q, for the motion stream) is certified with its instance, whose own facts do.
    read = {x.predicate for a in domain.actions for x in action_formulas(a) if isinstance(x, Atom)}
    read |= {x.predicate for ax in domain.axioms for x in subformulas(ax.body) if isinstance(x, Atom)}
    extra: dict[str, tuple[Atom, tuple[Atom, ...]]] = {}      # predicate -> (pattern, fluent atoms)
    for s in conditioned:
        flu = tuple(d for d in s.domain if d.predicate in fluents)
        for c in s.certified:
            if c.predicate not in read:
                continue
            missing = sorted({x for d in flu for x in d.args if x.startswith("?")} - set(c.args))
            if missing:
                raise NotSupported(f"stream {s.name!r}: its :domain names the fluent "
                                   f"{flu[0]} with {', '.join(missing)}, which its certified "
                                   f"fact {c} lacks (streams conditioned on action effects are "
                                   "planned only when the certified fact carries those variables)",
                                   streams.file)
            if c.predicate in fluents:
                raise NotSupported(f"stream {s.name!r} certifies {c.predicate!r}, which actions "
                                   "change, and its :domain names a fluent", streams.file)
            extra[c.predicate] = (c, flu)
    for s in streams.streams:
        for c in s.certified:
            if c.predicate in extra and s not in conditioned:
                raise NotSupported(f"{c.predicate!r} is certified by stream {s.name!r} and by a "
                                   "stream whose :domain names a fluent", streams.file)
    for r in streams.rules:
        for c in r.certified:
            if c.predicate in extra:
                raise NotSupported(f"{c.predicate!r} is certified by a rule and by a stream whose "
                                   ":domain names a fluent", streams.file)

    def rewrite(f: Formula) -> Formula:
        if isinstance(f, Atom):
            got = extra.get(f.predicate)
            if got is None:
                return f
            pattern, flu = got
            subst = dict(zip(pattern.args, f.args))
            return And((f,) + tuple(Atom(d.predicate, tuple(subst.get(x, x) for x in d.args)) for d in flu))
        if isinstance(f, Not):
            return Not(rewrite(f.arg))
        if isinstance(f, (And, Or)):
            return type(f)(tuple(rewrite(p) for p in f.parts))
        if isinstance(f, Imply):
            return Imply(rewrite(f.condition), rewrite(f.consequence))
        if isinstance(f, (Exists, Forall)):
            return type(f)(f.params, rewrite(f.body))
        return f

    def effects(es):
        return tuple(When(rewrite(e.condition), effects(e.effects)) if isinstance(e, When) else e
                     for e in es)

    actions = tuple(replace(a, precondition=rewrite(a.precondition), effects=effects(a.effects))
                    for a in domain.actions)
    axioms = tuple(Axiom(ax.head, ax.params, rewrite(ax.body)) for ax in domain.axioms)
    stripped = tuple(replace(s, domain=tuple(d for d in s.domain if d.predicate not in fluents))
                     if s in conditioned else s for s in streams.streams)
    return replace(domain, actions=actions, axioms=axioms), replace(streams, streams=stripped)
