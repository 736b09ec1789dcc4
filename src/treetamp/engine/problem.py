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
from treetamp.skeleton.instantiate import condition_on_fluents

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
                 actions: Mapping[str, Any] | None = None, motion_cost: str = "actions",
                 lax_init: bool = False) -> Problem:
    """Parse and check a problem; bad input raises InputError naming what is wrong.

    `domain` and `streams` are PDDL text, paths, or already parsed. `world` and `actions`
    are for problems whose streams read a simulator: see engine/runner.py. `lax_init`
    (PDDLStream's rule, treetamp.pddlstream): an initial fact whose predicate neither file
    declares is dropped with a warning instead of refused (nothing can read it)."""
    dom, sfile_ast = _parsed(domain, streams)
    # A stream conditioned on an action effect: the rewrite every consumer of the problem
    # (skeletons, replays, removable-action checks) must see alike; NotSupported up front.
    dom, sfile_ast = condition_on_fluents(dom, sfile_ast)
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
    pddl, dropped = _check_predicates(dom, sfile_ast, pddl, lax_init)
    kinds, costs = _bind_stream_map(dom, sfile_ast, stream_map)
    costs = _with_init_values(costs, numeric, table)
    values = {t.name: v for t, v in numeric if not t.args}
    return Problem(dom, sfile_ast, pddl, table, kinds, costs, values,
                   list(dom.warnings) + list(getattr(sfile_ast, "warnings", ())) + dropped,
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
    costs = _with_init_values(costs, pddl.numeric_init, table)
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


def _check_predicates(domain: Domain, streams: StreamFile, problem: PddlProblem, lax: bool = False
                      ) -> tuple[PddlProblem, list[str]]:
    """The problem with its atoms checked against the declarations; with `lax`, initial facts
    of undeclared predicates are dropped (with one warning per predicate), as PDDLStream
    keeps facts no action, axiom or stream reads (pybullet/pr2's `(AConf arm conf)`)."""
    known = dict((p, len(ps)) for p, ps in domain.predicates.items())
    for name, arity in streams.predicate_arities().items():
        known.setdefault(name, arity)
    from treetamp.lang.ast import subformulas

    unknown: dict[str, int] = {}
    if lax:
        for a in problem.init:
            if a.predicate not in known and unknown.setdefault(a.predicate, len(a.args)) != len(a.args):
                raise InputError(f"{a.predicate!r} is used with {unknown[a.predicate]} and with "
                                 f"{len(a.args)} arguments in the init, as in {a}", "<problem>")
    atoms = [a for a in problem.init if a.predicate not in unknown]
    atoms += [a for a in subformulas(problem.goal) if isinstance(a, Atom)]
    for a in atoms:
        if a.predicate == "=":
            continue
        if a.predicate not in known:
            raise InputError(f"unknown predicate {a.predicate!r} in {a}; the domain and stream "
                             "file declare: " + ", ".join(sorted(known)), "<problem>")
        if known[a.predicate] != len(a.args):
            raise InputError(f"{a.predicate!r} takes {known[a.predicate]} arguments, "
                             f"{a} has {len(a.args)}", "<problem>")
    if not unknown:
        return problem, []
    warnings = [f"<init>: warning: {sum(a.predicate == p for a in problem.init)} initial fact(s) "
                f"({p} ...) use a predicate neither the domain nor the stream file declares; "
                "nothing can read them, so they are left out" for p in sorted(unknown)]
    kept = tuple(a for a in problem.init if a.predicate not in unknown)
    return dataclasses.replace(problem, init=kept), warnings


def _with_init_values(costs: dict[str, Any], numeric, table: ValueTable) -> dict[str, Any]:
    """Function values the init states, `("=", ("ScanCost", a, b), 3)`: the runner reads a
    function's value through `costs`, so each such function gets a lookup there (falling
    back to the stream file's function for arguments the init does not cover)."""
    given: dict[str, dict[tuple[str, ...], float]] = {}
    for term, value in numeric:
        if term.args:
            given.setdefault(term.name, {})[term.args] = value
    if not given:
        return costs
    out = dict(costs)
    for name, values in given.items():
        out[name] = _InitValues(name, values, table, costs.get(name))
    return out


class _InitValues:
    """`fn(*values)`: the number the init gave the function on those values."""

    def __init__(self, name: str, values: dict, table: ValueTable, fallback=None) -> None:
        self.name, self.values, self.table, self.fallback = name, values, table, fallback

    def __call__(self, *args):
        key = tuple(self.table.known(a) for a in args)
        if key in self.values:
            return self.values[key]
        if self.fallback is not None:
            return self.fallback(*args)
        raise KeyError(f"the init gives no value for ({self.name} {' '.join(map(str, key))})")


def _bind_stream_map(domain: Domain, streams: StreamFile, stream_map: Mapping[str, Any] | None
                     ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The one place a stream name meets its Python callable.

    None is an empty map (a problem without streams needs none; PDDLStream accepts it there
    too). Every name must be a (:stream ...), (:predicate ...) or (:function ...) of the
    stream file, both ways: PDDLStream ignores extra names, but a misspelt or lost stream
    would then be found only when the search never calls it."""
    if stream_map is None:
        stream_map = {}
    if not isinstance(stream_map, Mapping):
        raise InputError(f"the stream map must be a dict from stream names to callables, got "
                         f"{type(stream_map).__name__} {stream_map!r:.60}", streams.file)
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
    known = ({s.name for s in streams.streams} | {p.head.predicate for p in streams.predicates}
             | {f.head.name for f in streams.functions})
    extra = [str(k) for k in stream_map if str(k).lower() not in known]
    if extra:
        raise InputError("the stream map names " + ", ".join(repr(m) for m in extra)
                         + ", which the stream file does not define (its names: "
                         + (", ".join(sorted(known)) or "none") + "); remove them or define them",
                         streams.file)
    return kinds, costs
