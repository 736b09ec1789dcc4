"""PDDLStream's language over the engine's stream kinds: PDDLProblem and the plan tuples,
the formula constructors (plain tuples), WildOutput, `from_gen_fn` / `from_fn` / `from_test`
and the rest of pddlstream.language.generator, stream info accepted with no effect, and the
plan-in-time helpers of pddlstream.language.temporal."""
from __future__ import annotations

import time
from collections import namedtuple
from typing import Callable, Iterable

from treetamp.engine import kinds

__all__ = ["PDDLProblem", "Solution", "Certificate", "Action", "DurativeAction", "SOLUTIONS", "TOTAL_COST",
           "INF", "AND", "OR", "NOT", "IMPLY", "EXISTS", "FORALL", "EQ", "MINIMIZE", "DEBUG",
           "WILD", "SEPARATOR", "VISUALIZATIONS_DIR", "ALGORITHMS", "FOCUSED_ALGORITHMS",
           "Output", "Fact", "And", "Or", "Not", "Imply", "Equal", "Minimize", "Exists",
           "ForAll", "get_prefix", "get_args", "is_parameter", "get_parameter_name", "is_plan",
           "get_length", "partition_facts", "get_constraints", "WildOutput", "OptimizerOutput",
           "UniqueOptValue", "SharedOptValue", "from_gen_fn", "from_list_gen_fn", "from_gen",
           "from_sampler", "from_list_fn", "from_fn", "from_test", "from_constant",
           "negate_test", "fn_from_constant", "outputs_from_boolean", "universe_test",
           "empty_test", "empty_gen", "StreamInfo", "FunctionInfo", "PredicateInfo",
           "PartialInputs", "add_opt_function", "defer_shared", "defer_unique", "never_defer",
           "get_defer_all_unbound", "get_defer_any_unbound", "PlanConstraints",
           "get_cost_scale", "retime_plan", "get_end", "compute_duration"]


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
