"""PDDLStream's names and calling conventions over treetamp's engine: switch by changing imports.

    # from pddlstream.language.generator import from_gen_fn, from_fn, from_test
    # from pddlstream.language.constants import PDDLProblem, And, Equal, TOTAL_COST
    # from pddlstream.algorithms.meta import solve
    from treetamp.pddlstream import (PDDLProblem, And, Equal, TOTAL_COST, from_gen_fn,
                                     from_fn, from_test, solve)

`solve(problem, max_time=...)` returns `(plan, cost, certificate)` with plan actions
`Action(name, args)`, as PDDLStream's does; `solve_focused`, `solve_incremental` and
`solve_from_pddl` (plain PDDL) too. PDDLStream's tuning arguments (algorithm, stream_info,
planner, unit_costs, ...) are accepted and have no effect: the extended tree search has its
own. The names PDDLStream's examples import from its other modules (`read`,
`get_file_path`, `Profiler`, `StreamInfo`, `defer_shared`, `retime_plan`, ...) are here too.

Laxities of PDDLStream kept: initial facts whose predicate neither file declares are
accepted with a warning (nothing can use them); a generator may yield `WildOutput(values,
facts)`: its facts join the initial state and the skeletons are planned again with them.
What the engine does not do is refused up front with `NotSupported` naming the feature:
temporal domains (`:durative-action`), optimizer streams (`(:optimizer ...)`), the 'debug'
stream map, skeleton constraints, actions a WildOutput proposes.
"""
from __future__ import annotations

import argparse
import contextvars
import os
import random
import shutil
import time
from collections import namedtuple
from dataclasses import replace
from typing import Any, Callable, Iterable

from treetamp.engine import kinds
from treetamp.engine.problem import make_problem, problem_from_pddl
from treetamp.engine.solve import solve as _solve
from treetamp.errors import InputError
from treetamp.lang.reader import NotSupported  # noqa: F401 - a PDDLStream feature treetamp lacks

PDDLProblem = namedtuple("PDDLProblem", ["domain_pddl", "constant_map", "stream_pddl", "stream_map",
                                         "init", "goal"])
Solution = namedtuple("Solution", ["plan", "cost", "certificate"])
Certificate = namedtuple("Certificate", ["all_facts", "preimage_facts"])
Action = namedtuple("Action", ["name", "args"])
DurativeAction = namedtuple("DurativeAction", ["name", "args", "start", "duration"])

TOTAL_COST = "total-cost"
INF = float("inf")
AND, OR, NOT, IMPLY, EXISTS, FORALL, EQ = "and", "or", "not", "imply", "exists", "forall", "="
MINIMIZE = "minimize"
DEBUG = "debug"
WILD = "*"
SEPARATOR = "\n" + 50 * "-" + "\n"
VISUALIZATIONS_DIR = "visualizations/"
ALGORITHMS = ("adaptive", "focused", "binding", "incremental")
FOCUSED_ALGORITHMS = ("adaptive", "focused", "binding")
SOLUTIONS: list = []              # PDDLStream keeps every solution found here; we add the last


# -- formulas (PDDLStream's constructors: plain tuples) ----------------------------------
def Output(*args):
    return tuple(args)


def Fact(predicate, args):
    return (predicate,) + tuple(args)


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


def Minimize(expression):
    return (MINIMIZE, expression)


def Exists(args, expression):
    return ("exists", tuple(args), expression) if args else expression


def ForAll(args, expression):
    return ("forall", tuple(args), expression) if args else expression


def get_prefix(expression):
    return expression[0]


def get_args(head):
    return head[1:]


def is_parameter(expression) -> bool:
    return isinstance(expression, str) and expression.startswith("?")


def get_parameter_name(expression):
    return expression[1:] if is_parameter(expression) else expression


def is_plan(plan) -> bool:
    return plan is not None


def get_length(plan):
    return len(plan) if is_plan(plan) else INF


def partition_facts(facts):
    """(functions, negated, positive), as PDDLStream splits a list of facts."""
    functions = [f for f in facts if f[0] == MINIMIZE]
    negated = [f[1] for f in facts if f[0] == NOT]
    positive = [f for f in facts if f[0] not in (MINIMIZE, NOT)]
    return functions, negated, positive


def get_constraints(formula):
    if formula is None or formula is True:
        return []
    return list(formula[1:]) if formula[0] == AND else [formula]


# -- stream outputs -----------------------------------------------------------------------
class WildOutput:
    """What a stream may return instead of its outputs: `values` (output tuples) and `facts`
    (any facts over Python values, new objects included) it certifies besides."""

    def __init__(self, values=(), facts=(), actions=(), enumerated=False, replan=False) -> None:
        self.values, self.facts, self.actions = list(values), list(facts), list(actions)
        self.enumerated, self.replan = enumerated, replan

    def __repr__(self) -> str:
        return f"WildOutput(values={self.values!r}, facts={self.facts!r})"


class OptimizerOutput(WildOutput):
    """Named for the examples that import it; optimizer streams are refused."""


class UniqueOptValue(namedtuple("UniqueOptValue", ["instance", "sequence_index", "output"])):
    """PDDLStream's optimistic values; treetamp never passes placeholders to a function."""


class SharedOptValue(namedtuple("SharedOptValue", ["stream", "inputs", "input_objects", "output"])):
    pass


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


def outputs_from_boolean(boolean):
    return tuple() if boolean else None


def universe_test(*args, **kwargs) -> bool:
    return True


def empty_test(*args, **kwargs) -> bool:
    return False


def empty_gen(*args, **kwargs):
    return iter(())


class StreamInfo:
    """Accepted for compatibility; the tree search needs no per-stream tuning."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


FunctionInfo = PredicateInfo = StreamInfo


class PartialInputs(StreamInfo):
    pass


def add_opt_function(name, base_fn, stream_map, stream_info, constant=0., coefficient=1., **kwargs):
    """The function `constant + coefficient * base_fn(...)` under `name` (its optimistic
    value, PDDLStream's other half, has no use here)."""
    stream_map[name] = lambda *args, **kw: constant + coefficient * base_fn(*args, **kw)
    stream_info[name] = FunctionInfo(**kwargs)
    return stream_map, stream_info


def _defer(*args, **kwargs) -> bool:
    return False


defer_shared = defer_unique = never_defer = _defer


def get_defer_all_unbound(inputs="") -> Callable:
    return _defer


def get_defer_any_unbound(inputs="") -> Callable:
    return _defer


class PlanConstraints:
    """Accepted; only `skeletons` matters, and it is refused (see solve)."""

    def __init__(self, skeletons=None, groups=None, exact=True, hint=False, max_cost=INF) -> None:
        self.skeletons, self.groups, self.exact, self.hint, self.max_cost = (skeletons, groups, exact,
                                                                             hint, max_cost)


def get_cost_scale() -> float:
    return 1.0


# -- plans in time (pddlstream.language.temporal) -----------------------------------------
def retime_plan(plan, duration=1):
    if plan is None:
        return None
    return [DurativeAction(name, args, i * duration, duration) for i, (name, args) in enumerate(plan)]


def get_end(action) -> float:
    return action.start + action.duration


def compute_duration(plan) -> float:
    if not plan:
        return 0.0
    return max(get_end(a) for a in plan) - min(a.start for a in plan)


# -- the helpers PDDLStream's examples import from pddlstream.utils -------------------------
def read(filename) -> str:
    with open(filename) as f:
        return f.read()


def get_file_path(file, rel_path) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(file)), rel_path)


def read_pddl(this_file, pddl_filename) -> str:
    return read(get_file_path(this_file, pddl_filename))


def read_pddl_pair(file, **kwargs) -> tuple[str, str]:
    return read_pddl(file, "domain.pddl"), read_pddl(file, "problem.pddl")


def ensure_dir(f) -> None:
    d = os.path.dirname(f)
    if d and not os.path.exists(d):
        os.makedirs(d)


def safe_rm_dir(d) -> None:
    if os.path.exists(d):
        shutil.rmtree(d)


def elapsed_time(start_time) -> float:
    return time.time() - start_time


def safe_zip(sequence1, sequence2):
    if len(sequence1) != len(sequence2):
        raise ValueError(f"lengths differ: {len(sequence1)} and {len(sequence2)}")
    return zip(sequence1, sequence2)


def flatten(iterable_of_iterables):
    return (item for iterable in iterable_of_iterables for item in iterable)


def find_unique(test, sequence):
    found = [item for item in sequence if test(item)]
    if len(found) != 1:
        raise RuntimeError(f"{len(found)} elements satisfy the test, expected one")
    return found[0]


def implies(a, b) -> bool:
    return not a or b


def randomize(iterable) -> list:
    sequence = list(iterable)
    random.shuffle(sequence)
    return sequence


def inf_generator():
    i = 0
    while True:
        yield i
        i += 1


def inclusive_range(start, stop, step=1) -> list:
    out, x = [], start
    while x < stop:
        out.append(x)
        x += step
    return out + [stop] if out and out[-1] != stop and abs(out[-1] + step - stop) < 1e-9 else out


def str_eq(s1, s2, ignore_case=True) -> bool:
    return s1.lower() == s2.lower() if ignore_case else s1 == s2


def str_from_object(obj, ndigits=None) -> str:
    if type(obj) is list:
        return "[" + ", ".join(str_from_object(x, ndigits) for x in obj) + "]"
    if type(obj) is tuple:
        return "(" + ", ".join(str_from_object(x, ndigits) for x in obj) + ")"
    if isinstance(obj, dict):
        items = sorted((str_from_object(k, ndigits), str_from_object(v, ndigits)) for k, v in obj.items())
        return "{" + ", ".join(f"{k}: {v}" for k, v in items) + "}"
    if isinstance(obj, (set, frozenset)):
        return "{" + ", ".join(sorted(str_from_object(x, ndigits) for x in obj)) + "}"
    if ndigits is not None and isinstance(obj, float):
        return f"{round(obj, ndigits) + 0.0:.{ndigits}f}"
    return str(obj)


def sorted_str_from_list(obj, **kwargs) -> str:
    return "[" + ", ".join(sorted(str_from_object(x, **kwargs) for x in obj)) + "]"


def user_input(message="") -> str:
    return input(message)


class Profiler:
    """Accepted as a context manager; profiles nothing (cProfile would slow the solve)."""

    def __init__(self, field=None, num=10) -> None:
        self.field, self.num = field, num

    def __enter__(self) -> "Profiler":
        return self

    def __exit__(self, *exc) -> bool:
        return False


def create_parser(default_algorithm="adaptive") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    parser.add_argument("-a", "--algorithm", type=str, default=default_algorithm,
                        help="accepted for PDDLStream's examples; treetamp has one algorithm")
    parser.add_argument("-u", "--unit", action="store_true", help="accepted; no effect")
    return parser


# -- problems -------------------------------------------------------------------------------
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


def to_engine(problem: PDDLProblem, extra_init: Iterable[tuple] = ()):
    """The engine's Problem of a PDDLProblem (with `extra_init` facts: a WildOutput's)."""
    from treetamp.lang.pddl import parse_domain

    _refuse(problem)
    domain = parse_domain(problem.domain_pddl, "<domain>")
    streams = _merge(_texts(problem.stream_pddl), domain)
    stream_map, unused = _defined_only(problem.stream_map, streams)
    engine = make_problem(domain, streams, list(problem.init) + list(extra_init), problem.goal,
                          _wild_aware(stream_map, streams), problem.constant_map, lax_init=True)
    if unused:
        engine.warnings.append("<stream map>: warning: no stream, predicate or function of the "
                               "stream file is named " + ", ".join(map(repr, unused))
                               + "; left out, as PDDLStream does")
    return engine


def _defined_only(stream_map, streams) -> tuple[Any, list[str]]:
    """PDDLStream ignores stream-map names its stream files do not define (its examples keep
    entries for optional files); the engine refuses them, so they are left out here."""
    if not isinstance(stream_map, dict):
        return stream_map, []
    known = set()
    if streams is not None:
        known = ({s.name for s in streams.streams} | {p.head.predicate for p in streams.predicates}
                 | {f.head.name for f in streams.functions})
    unused = [str(k) for k in stream_map if str(k).lower() not in known]
    return {k: v for k, v in stream_map.items() if str(k) not in unused}, unused


def _merge(texts: list[str], domain):
    """Several stream files as one StreamFile (PDDLStream takes a list); each keeps its own
    name in error messages."""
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


# -- WildOutput: facts a stream certifies besides its outputs ---------------------------------
_WILD: contextvars.ContextVar = contextvars.ContextVar("treetamp_wild_facts", default=None)


class _WildFacts:
    """The facts WildOutputs brought during one solve, each once (by content)."""

    def __init__(self) -> None:
        self.facts: list[tuple] = []
        self._keys: set = set()
        self.fresh = False              # facts arrived that the skeletons have not seen
        self.refused = ""               # what a stream asked for that treetamp does not do

    def add(self, output: WildOutput) -> None:
        if output.actions:
            # Raised by solve, not here: inside a stream call it would be that call's failure.
            self.refused = ("WildOutput(actions=...) is not supported: streams may certify facts, "
                            "not add actions")
            self.fresh = True           # stops the search
            return
        for f in output.facts:
            key = tuple(_content_key(x) for x in f)
            if key not in self._keys:
                self._keys.add(key)
                self.facts.append(tuple(f))
                self.fresh = True


def _content_key(value):
    try:
        hash(value)
        return value
    except TypeError:
        pass
    tobytes = getattr(value, "tobytes", None)
    if tobytes is not None:        # numpy arrays: the same pose computed again is the same fact
        return ("array", str(getattr(value, "dtype", "")), getattr(value, "shape", None), tobytes())
    if isinstance(value, (list, tuple)):
        return ("seq",) + tuple(_content_key(x) for x in value)
    return ("id", id(value))


def _unwild(value):
    """A stream's answer with a WildOutput's facts taken out: its values as the answer."""
    if isinstance(value, WildOutput):
        sink = _WILD.get()
        if sink is not None:
            sink.add(value)
        return list(value.values)
    return value


def _wild_aware(stream_map, streams) -> dict:
    """The stream map with every stream's callable unpacking WildOutputs (PDDLStream's raw
    stream-map entries are generators of output lists, which the engine takes as they are)."""
    if not isinstance(stream_map, dict) or streams is None:
        return stream_map
    out = dict(stream_map)
    lower = {str(k).lower(): k for k in stream_map}
    for s in streams.streams:
        key = lower.get(s.name)
        if key is None:
            continue
        try:
            kind = kinds.as_kind(stream_map[key], bool(s.outputs))
        except TypeError:
            continue                 # make_problem names the bad entry
        out[key] = replace(kind, fn=_unwild_fn(kind))
    return out


def _unwild_fn(kind) -> Callable:
    fn = kind.fn
    if isinstance(kind, kinds.Generator):
        def gen(*args, **kwargs):
            for item in fn(*args, **kwargs):
                yield _unwild(item)
        return gen
    if isinstance(kind, (kinds.Function, kinds.Sampler)):
        def one(*args, **kwargs):
            # a function has one answer: a WildOutput's first values tuple, None without one
            raw = fn(*args, **kwargs)
            if isinstance(raw, WildOutput):
                values = _unwild(raw)
                return values[0] if values else None
            return raw
        return one
    return lambda *args, **kwargs: _unwild(fn(*args, **kwargs))


# -- solving --------------------------------------------------------------------------------
def solve(problem: PDDLProblem, algorithm: str = "adaptive", constraints=None, stream_info=None,
          max_time: float = 60.0, max_iterations=None, success_cost=INF, verbose: bool = False,
          seed: int | None = None, k: int = 5, policy: Any = "random", **kwargs) -> Solution:
    """PDDLStream's `solve`: `(plan, cost, certificate)`; `(None, inf, certificate)` when no
    plan was found. `seed=None` (PDDLStream's behaviour) leaves `random` and `numpy.random`
    as they are; an int makes the solve reproducible. When a WildOutput brings new facts the
    search stops, and the skeletons are planned again with them in the initial state."""
    if constraints is not None and getattr(constraints, "skeletons", None):
        raise NotSupported("PlanConstraints(skeletons=...) is not supported: treetamp chooses "
                           "among K* skeletons itself", "<solve>")
    max_time = 60.0 if max_time is None or max_time == INF else float(max_time)
    start = time.monotonic()
    wild = _WildFacts()
    token = _WILD.set(wild)
    try:
        while True:
            wild.fresh = False
            engine_problem = to_engine(problem, wild.facts)
            left = max_time - (time.monotonic() - start)
            sol = _solve(engine_problem, policy=policy, seed=seed, time_limit=max(0.0, left), k=k,
                         stop=lambda: wild.fresh)
            if wild.refused:
                raise NotSupported(wild.refused, "<stream map>")
            if sol.solved or not wild.fresh or max_time - (time.monotonic() - start) <= 0:
                break
    finally:
        _WILD.reset(token)
    if verbose:
        print(f"treetamp: solved={sol.solved} cost={sol.cost:g} stats={sol.stats}")
    facts = [tuple(f) for f in problem.init] + wild.facts + list(sol.facts)
    cert = Certificate(facts, list(sol.facts))
    if not sol.solved:
        return Solution(None, INF, cert)
    plan = [Action(a.name, a.args) for a in sol.plan]
    SOLUTIONS.append(Solution(plan, sol.cost, cert))
    return Solution(plan, sol.cost, cert)


def solve_focused(problem: PDDLProblem, **kwargs) -> Solution:
    return solve(problem, algorithm="focused", **kwargs)


def solve_incremental(problem: PDDLProblem, **kwargs) -> Solution:
    return solve(problem, algorithm="incremental", **kwargs)


def solve_from_pddl(domain_pddl: str, problem_pddl: str, planner=None, max_time: float = 60.0,
                    **kwargs) -> tuple[list | None, float]:
    """A plain PDDL problem (no streams): `(plan, cost)`, plan a list of `(name, args)` with
    the objects' names; `(None, inf)` when there is none."""
    from treetamp.lang.ast import StreamFile
    from treetamp.lang.pddl import parse_domain, parse_problem

    domain = parse_domain(domain_pddl, "<domain>")
    pddl = parse_problem(problem_pddl, domain, "<problem>")
    engine_problem = problem_from_pddl(domain, StreamFile("none", ()), pddl, {})
    sol = _solve(engine_problem, time_limit=60.0 if max_time == INF else max_time)
    if not sol.solved:
        return None, INF
    return [Action(a.name, a.args) for a in sol.plan], sol.cost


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
