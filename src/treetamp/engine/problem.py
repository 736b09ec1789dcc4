"""A problem of the engine: domain and stream PDDL, facts over Python values, a goal, a stream map.

Facts and goals are tuples, as in PDDLStream: `("AtPose", "A", pose)` with any Python
values as arguments; `("and", f, ...)`, `("or", ...)`, `("not", f)`, `("imply", a, b)`,
`("exists", ["?x", ...], f)`, `("forall", [...], f)`; `("=", ("Cost",), 1)` in the init
gives a function its value. Strings starting with `?` are variables inside a quantifier.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from treetamp.engine.kinds import Cost, as_kind
from treetamp.engine.values import ValueTable
from treetamp.errors import InputError
from treetamp.lang.ast import (And, Atom, Domain, Exists, Forall, FuncTerm, Imply, Not, Or, Param,
                               Problem as PddlProblem, StreamFile)
from treetamp.lang.pddl import parse_domain
from treetamp.lang.streams import parse_streams

CONNECTIVES = {"and", "or", "not", "imply", "exists", "forall"}


def _text(source: str | Path, what: str) -> tuple[str, str]:
    """(text, file name) of PDDL given as text or as a path."""
    if isinstance(source, Path) or ("(" not in str(source) and Path(str(source)).is_file()):
        path = Path(source)
        if not path.is_file():
            raise InputError(f"no such {what} file", str(path))
        return path.read_text(), str(path)
    return str(source), f"<{what}>"


@dataclass
class Problem:
    """Everything a solve needs, parsed and checked. Build it with `make_problem`."""

    domain: Domain
    streams: StreamFile
    pddl: PddlProblem
    table: ValueTable
    stream_map: dict[str, Any]            # stream / predicate name -> kind
    costs: dict[str, Any]                 # function name -> callable
    constant_values: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    world: Any = None                     # save() / restore(token): a simulator, or None
    actions: dict[str, Any] = field(default_factory=dict)   # action -> world update
    motion_cost: str = "actions"          # eq. 2's motion cost: "actions" costs or "streams"' cost=


def _parsed(domain, streams) -> tuple[Domain, StreamFile]:
    if isinstance(domain, Domain):
        dom = domain
    else:
        dtext, dfile = _text(domain, "domain")
        dom = parse_domain(dtext, dfile)
    if isinstance(streams, StreamFile):
        return dom, streams
    if streams is None:
        return dom, StreamFile("none", ())
    stext, sfile = _text(streams, "stream")
    return dom, parse_streams(stext, sfile, dom)


def make_problem(domain: str | Path | Domain, streams: str | Path | StreamFile | None,
                 init: Iterable[tuple], goal: Any, stream_map: Mapping[str, Any],
                 constants: Mapping[str, Any] | None = None, world: Any = None,
                 actions: Mapping[str, Any] | None = None, motion_cost: str = "actions") -> Problem:
    """Parse and check a problem; bad input raises InputError naming what is wrong.

    `domain` and `streams` are PDDL text, paths, or already parsed. `world` and `actions`
    are for problems whose streams read a simulator: see engine/runner.py."""
    dom, sfile_ast = _parsed(domain, streams)
    dfile = dom.file
    table = ValueTable()
    declared = {c.name for c in dom.constants}
    for name, value in (constants or {}).items():
        lname = str(name).lower()
        if lname not in declared:
            raise InputError(f"constant {name!r} is not declared in the domain's (:constants ...)", dfile)
        table.bind(lname, value)
    for c in dom.constants:
        if c.name not in table:
            table.bind(c.name, c.name)
    atoms: list[Atom] = []
    numeric: list[tuple[FuncTerm, float]] = []
    for i, f in enumerate(init):
        where = f"init fact {i}"
        if not isinstance(f, (tuple, list)) or not f:
            raise InputError(f"{where}: expected a tuple such as ('AtPose', 'A', pose), got {f!r}", "<init>")
        if str(f[0]) == "=":
            if len(f) != 3 or not isinstance(f[1], (tuple, list)):
                raise InputError(f"{where}: expected ('=', (FUNCTION, args...), number), got {f!r}", "<init>")
            head = f[1]
            numeric.append((FuncTerm(str(head[0]).lower(), tuple(table.name(a) for a in head[1:])),
                            float(f[2])))
            continue
        atoms.append(Atom(str(f[0]).lower(), tuple(table.name(a) for a in f[1:])))
    goal_f = formula(goal, table, set(), "<goal>")
    objects = tuple(Param(n) for n in table.names() if n not in declared)
    pddl = PddlProblem("engine-problem", dom.name, objects, tuple(atoms), tuple(numeric), goal_f,
                       ("minimize", FuncTerm("total-cost")))
    _check_predicates(dom, sfile_ast, pddl)
    kinds, costs = _bind_stream_map(dom, sfile_ast, stream_map)
    values = {t.name: v for t, v in numeric if not t.args}
    return Problem(dom, sfile_ast, pddl, table, kinds, costs, values,
                   list(dom.warnings) + list(getattr(sfile_ast, "warnings", ())),
                   world, dict(actions or {}), motion_cost)


def problem_from_pddl(domain: Domain, streams: StreamFile, pddl: PddlProblem,
                      stream_map: Mapping[str, Any], values: Mapping[str, Any] | None = None,
                      world: Any = None, actions: Mapping[str, Any] | None = None,
                      motion_cost: str = "actions") -> Problem:
    """A problem already written as PDDL: its objects stand for themselves (their names as
    strings) unless `values` gives one (`{"q0": BaseConf(...)}`)."""
    table = ValueTable()
    for c in domain.constants:
        table.bind(c.name, (values or {}).get(c.name, c.name))
    for o in pddl.objects:
        table.bind(o.name, (values or {}).get(o.name, o.name))
    kinds, costs = _bind_stream_map(domain, streams, stream_map)
    consts = {t.name: v for t, v in pddl.numeric_init if not t.args}
    return Problem(domain, streams, pddl, table, kinds, costs, consts, [], world,
                   dict(actions or {}), motion_cost)


def formula(f: Any, table: ValueTable, scope: set[str], where: str):
    """A goal given as nested tuples, as the AST."""
    if not isinstance(f, (tuple, list)) or not f:
        raise InputError(f"expected a formula such as ('and', ...) or ('On', 'b', 's'), got {f!r}", where)
    head = str(f[0]).lower()
    if head in ("and", "or"):
        parts = tuple(formula(p, table, scope, where) for p in f[1:])
        return And(parts) if head == "and" else Or(parts)
    if head == "not":
        if len(f) != 2:
            raise InputError(f"expected ('not', FORMULA), got {f!r}", where)
        return Not(formula(f[1], table, scope, where))
    if head == "imply":
        if len(f) != 3:
            raise InputError(f"expected ('imply', A, B), got {f!r}", where)
        return Imply(formula(f[1], table, scope, where), formula(f[2], table, scope, where))
    if head in ("exists", "forall"):
        if len(f) != 3 or not isinstance(f[1], (tuple, list)):
            raise InputError(f"expected ('{head}', ['?x', ...], FORMULA), got {f!r}", where)
        params = tuple(Param(str(v).lower()) for v in f[1])
        if not all(p.name.startswith("?") for p in params):
            raise InputError(f"quantified variables must start with '?': {list(f[1])!r}", where)
        body = formula(f[2], table, scope | {p.name for p in params}, where)
        return (Exists if head == "exists" else Forall)(params, body)

    def term(a: Any) -> str:
        if isinstance(a, str) and a.startswith("?"):
            if a.lower() not in scope:
                raise InputError(f"variable {a!r} is not bound by an exists or forall", where)
            return a.lower()
        return table.name(a)
    return Atom("=" if head == "=" else head, tuple(term(a) for a in f[1:]))


def _check_predicates(domain: Domain, streams: StreamFile, problem: PddlProblem) -> None:
    known = dict((p, len(ps)) for p, ps in domain.predicates.items())
    for name, arity in streams.predicate_arities().items():
        known.setdefault(name, arity)
    from treetamp.lang.ast import subformulas

    atoms = list(problem.init) + [a for a in subformulas(problem.goal) if isinstance(a, Atom)]
    for a in atoms:
        if a.predicate == "=":
            continue
        if a.predicate not in known:
            raise InputError(f"unknown predicate {a.predicate!r} in {a}; the domain and stream "
                             "file declare: " + ", ".join(sorted(known)), "<problem>")
        if known[a.predicate] != len(a.args):
            raise InputError(f"{a.predicate!r} takes {known[a.predicate]} arguments, "
                             f"{a} has {len(a.args)}", "<problem>")


def _bind_stream_map(domain: Domain, streams: StreamFile, stream_map: Mapping[str, Any]
                     ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The one place a stream name meets its Python callable."""
    given = {str(k).lower(): v for k, v in stream_map.items()}
    kinds: dict[str, Any] = {}
    missing = []
    for s in streams.streams:
        if s.name not in given:
            missing.append(s.name)
            continue
        try:
            kind = as_kind(given[s.name], bool(s.outputs))
        except TypeError as exc:
            raise InputError(f"stream {s.name!r}: {exc}", streams.file) from None
        if s.fluents and not getattr(kind, "fluents", False):
            kind = dataclasses.replace(kind, fluents=True)
        kinds[s.name] = kind
    for p in streams.predicates:
        name = p.head.predicate
        if name not in given:
            missing.append(name)
        else:
            kinds[name] = as_kind(given[name], False)
    costs: dict[str, Any] = {}
    for f in streams.functions:
        name = f.head.name
        fn = given.get(name)
        if isinstance(fn, Cost):
            fn = fn.fn
        if fn is None:
            missing.append(name)
        elif not callable(fn):
            raise InputError(f"function {name!r}: expected a callable returning a number", streams.file)
        else:
            costs[name] = fn
    if missing:
        raise InputError("the stream map has no entry for " + ", ".join(repr(m) for m in missing)
                         + "; every (:stream ...), (:predicate ...) and (:function ...) of the "
                         "stream file needs one", streams.file)
    return kinds, costs
