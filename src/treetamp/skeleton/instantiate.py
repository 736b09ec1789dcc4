"""Optimistic instantiation: every stream whose domain holds yields placeholder outputs, in layers."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Collection

from treetamp.lang.ast import Atom, Domain, Param, Problem, StreamFile
from treetamp.lang.semantics import Fact, FactIndex, fact, match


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
                decided: Collection[tuple[str, tuple[str, ...]]] = ()) -> Optimistic:
    """Apply every stream and rule to the facts in layers until nothing new or the bounds.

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
    for level in range(1, max_levels + 1):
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
