"""PDDLStream's names and calling conventions over treetamp's engine: switch by changing imports.

    # from pddlstream.language.generator import from_gen_fn, from_fn, from_test
    # from pddlstream.language.constants import PDDLProblem, And, Equal, TOTAL_COST
    # from pddlstream.algorithms.meta import solve
    from treetamp.pddlstream import (PDDLProblem, And, Equal, TOTAL_COST, from_gen_fn,
                                     from_fn, from_test, solve)

`solve(problem, max_time=...)` returns `(plan, cost, certificate)` with plan actions
`Action(name, args)`, as PDDLStream's does. PDDLStream's tuning arguments (algorithm,
stream_info, planner, unit_costs, ...) are accepted and have no effect: the extended tree
search has its own. What the engine does not do fails with a clear message: temporal
domains (`:durative-action`), optimizer streams (`(:optimizer ...)`), the 'debug' stream
map, skeleton constraints.
"""
from __future__ import annotations

from collections import namedtuple
from typing import Any, Callable, Iterable

from treetamp.engine import kinds
from treetamp.engine.problem import make_problem
from treetamp.engine.solve import solve as _solve
from treetamp.errors import InputError

PDDLProblem = namedtuple("PDDLProblem", ["domain_pddl", "constant_map", "stream_pddl", "stream_map",
                                         "init", "goal"])
Solution = namedtuple("Solution", ["plan", "cost", "certificate"])
Certificate = namedtuple("Certificate", ["all_facts", "preimage_facts"])
Action = namedtuple("Action", ["name", "args"])

TOTAL_COST = "total-cost"
INF = float("inf")


class NotSupported(InputError):
    """A PDDLStream feature the engine does not have."""


# -- formulas (PDDLStream's constructors: plain tuples) ----------------------------------
def Output(*args):
    return tuple(args)


def And(*expressions):
    return expressions[0] if len(expressions) == 1 else ("and",) + expressions


def Or(*expressions):
    return expressions[0] if len(expressions) == 1 else ("or",) + expressions


def Not(expression):
    return ("not", expression)


def Imply(expression1, expression2):
    return ("imply", expression1, expression2)


def Equal(expression1, expression2):
    return ("=", expression1, expression2)


def Exists(args, expression):
    return ("exists", tuple(args), expression) if args else expression


def ForAll(args, expression):
    return ("forall", tuple(args), expression) if args else expression


# -- stream kinds (pddlstream.language.generator) -----------------------------------------
def from_gen_fn(gen_fn: Callable) -> kinds.Generator:
    """Each output the generator yields is one draw."""
    return kinds.Generator(gen_fn)


def from_list_gen_fn(list_gen_fn: Callable) -> kinds.Generator:
    """Each yielded list holds several draws."""
    return kinds.Generator(list_gen_fn)


def from_gen(gen: Iterable) -> kinds.Generator:
    return kinds.Generator(lambda *args: gen)


def from_sampler(sampler: Callable, max_attempts: int | None = None) -> kinds.Generator:
    """A sampler called again for every draw (a None result is a failed draw)."""
    def gen_fn(*args, **kwargs):
        n = 0
        while max_attempts is None or n < max_attempts:
            n += 1
            yield sampler(*args, **kwargs)
    return kinds.Generator(gen_fn)


def from_list_fn(list_fn: Callable) -> kinds.ListFn:
    """A discrete decision over the returned list of outputs."""
    return kinds.ListFn(list_fn)


def from_fn(fn: Callable) -> kinds.Function:
    """One output tuple, or None when there is none."""
    return kinds.Function(fn)


def from_test(test: Callable) -> kinds.Test:
    return kinds.Test(test)


def from_constant(constant) -> kinds.Function:
    return kinds.Function(lambda *args, **kwargs: constant)


def negate_test(test: Callable) -> Callable:
    return lambda *args, **kwargs: not test(*args, **kwargs)


def fn_from_constant(constant) -> Callable:
    return lambda *args, **kwargs: constant


class StreamInfo:
    """Accepted for compatibility; the tree search needs no per-stream tuning."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


FunctionInfo = StreamInfo
PredicateInfo = StreamInfo


def _texts(stream_pddl) -> list[str]:
    if stream_pddl is None:
        return []
    if isinstance(stream_pddl, str):
        return [stream_pddl]
    return list(stream_pddl)


def _refuse(problem: PDDLProblem) -> None:
    if ":durative-action" in problem.domain_pddl.lower():
        raise NotSupported("temporal domains (:durative-action) are not supported by treetamp",
                           "<domain>")
    for text in _texts(problem.stream_pddl):
        if "(:optimizer" in text.lower():
            raise NotSupported("optimizer streams ((:optimizer ...)) are not supported by treetamp",
                               "<stream>")
    if isinstance(problem.stream_map, str):
        raise NotSupported(f"stream_map={problem.stream_map!r} (PDDLStream's debug modes) is not "
                           "supported: give a dict from stream names to callables", "<stream map>")


def to_engine(problem: PDDLProblem):
    """The engine's Problem of a PDDLProblem."""
    from treetamp.lang.pddl import parse_domain

    _refuse(problem)
    domain = parse_domain(problem.domain_pddl, "<domain>")
    return make_problem(domain, _merge(_texts(problem.stream_pddl), domain), problem.init,
                        problem.goal, problem.stream_map, problem.constant_map)


def _merge(texts: list[str], domain):
    """Several stream files as one StreamFile (PDDLStream takes a list); each keeps its own
    name in error messages."""
    from dataclasses import replace

    from treetamp.lang.ast import StreamFile
    from treetamp.lang.streams import parse_streams

    files = [parse_streams(t, f"<stream {i}>" if len(texts) > 1 else "<stream>", domain)
             for i, t in enumerate(texts)]
    if not files:
        return None
    if len(files) == 1:
        return files[0]
    names = [st.name for f in files for st in f.streams]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"stream {dup[0]!r} is defined in two stream files", "<stream>")
    merged = StreamFile("merged", tuple(st for f in files for st in f.streams),
                        tuple(x for f in files for x in f.functions),
                        tuple(x for f in files for x in f.predicates),
                        tuple(x for f in files for x in f.rules), "<streams>")
    return replace(merged, warnings=tuple(w for f in files for w in f.warnings))


def solve(problem: PDDLProblem, algorithm: str = "adaptive", constraints=None, stream_info=None,
          max_time: float = 60.0, max_iterations=None, success_cost=INF, verbose: bool = False,
          seed: int | None = None, k: int = 5, policy: Any = "random", **kwargs) -> Solution:
    """PDDLStream's `solve`: `(plan, cost, certificate)`; `(None, inf, certificate)` when no
    plan was found. `seed=None` (PDDLStream's behaviour) leaves `random` and `numpy.random`
    as they are; an int makes the solve reproducible."""
    if constraints is not None and getattr(constraints, "skeletons", None):
        raise NotSupported("PlanConstraints(skeletons=...) is not supported: treetamp chooses "
                           "among K* skeletons itself", "<solve>")
    engine_problem = to_engine(problem)
    sol = _solve(engine_problem, policy=policy, seed=seed, time_limit=max_time, k=k)
    if verbose:
        print(f"treetamp: solved={sol.solved} cost={sol.cost:g} stats={sol.stats}")
    facts = [tuple(f) for f in problem.init] + list(sol.facts)
    cert = Certificate(facts, list(sol.facts))
    if not sol.solved:
        return Solution(None, INF, cert)
    return Solution([Action(a.name, a.args) for a in sol.plan], sol.cost, cert)


def print_solution(solution: Solution) -> None:
    plan, cost, _ = solution
    print(f"Solved: {plan is not None}")
    print(f"Cost: {cost:.3f}")
    if plan is None:
        return
    print(f"Length: {len(plan)}")
    for i, (name, args) in enumerate(plan, 1):
        print(f"{i:2d}) {name} {' '.join(map(_brief, args))}")


def _brief(v: Any) -> str:
    text = str(v).replace("\n", " ")
    return text if len(text) <= 40 else text[:37] + "..."
