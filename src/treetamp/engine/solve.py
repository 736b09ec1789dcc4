"""`solve(problem)`: skeletons from K*, bound by the extended tree search through the stream map."""
from __future__ import annotations

import math
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from treetamp.engine.budget import Budget, check_limits
from treetamp.engine.globalrng import GlobalGenerators
from treetamp.engine.kinds import Test
from treetamp.engine.problem import Problem
from treetamp.engine.runner import StreamMapRunner
from treetamp.engine.skeletons import SkeletonSource
from treetamp.lang.ast import Atom
from treetamp.lang.semantics import FactIndex, fact, match
from treetamp.search.config import SearchConfig
from treetamp.skeleton.types import StreamStep, is_placeholder


@dataclass(frozen=True)
class PlanAction:
    """One action of a plan, its arguments as the Python values they stand for."""

    name: str
    args: tuple

    def __iter__(self):             # `name, args = action`, as PDDLStream's Action unpacks
        return iter((self.name, self.args))

    def __getitem__(self, i):
        return (self.name, self.args)[i]


@dataclass
class Solution:
    solved: bool
    plan: list[PlanAction] | None
    cost: float
    stats: dict[str, Any]
    failures: dict[str, dict[str, int]]        # stream -> reason -> count
    facts: list[tuple] = field(default_factory=list)   # certified facts the plan relies on
    stop_reason: str = ""
    tree: Any = field(default=None, repr=False)
    result: Any = field(default=None, repr=False)
    # A robot plan keeps every action (its motions were planned through them), so how many
    # are removable is only a report: asked after the solve's clock (`removable()`), it does
    # not count as planning time (0.4-0.9 s on a 140-action sorting plan).
    removable: Any = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return self.solved


def decide_real_tests(problem: Problem, runner: StreamMapRunner):
    """Tests whose inputs are all real objects, evaluated before planning (PDDLStream's eager
    tests): a true one's facts join the init, a false one is never assumed optimistically.
    Without this `(Contain A p0 red)` of a box still outside the region would be assumed, and
    with it the goal, in the initial state."""
    facts = FactIndex(fact(a) for a in problem.pddl.init)
    decided, extra = [], []
    for s in problem.streams.streams:
        if s.outputs or not isinstance(problem.stream_map.get(s.name), Test):
            continue
        for args in sorted({tuple(m[v] for v in s.inputs) for m in match(s.domain, facts)}):
            decided.append((s.name, args))
            step = StreamStep(s.name, args, ())
            out = runner.run(step, {}, None, runner.root_state(), None)
            if out.ok:
                subst = dict(zip(s.inputs, args))
                extra += [Atom(a.predicate, tuple(subst.get(x, x) for x in a.args)) for a in s.certified]
    return decided, tuple(extra)


def solve(problem: Problem, policy: Any = "random", seed: int | None = 0, time_limit: float = 60.0,
          k: int = 5, config: SearchConfig | None = None, max_levels: int = 8,
          max_k: int = 160, skeletons: Any = None, started: float | None = None,
          stop: Callable[[], bool] | None = None) -> Solution:
    """Plan `problem`: the first plan the search binds completely, or None with the reasons.

    `seed` seeds this solve's tree and, for streams that draw from `random` / `numpy.random`
    themselves, those global generators too when no other solve is running (their states are
    put back afterwards; engine/globalrng.py); None leaves the globals alone. A stream call
    still running at the time limit is interrupted in the main thread (engine/budget.py).
    Limits out of range raise SolveArgumentError (an InputError and a ValueError) first.

    `skeletons(problem, pddl, decided, fluents, k, max_k, max_levels, budget_s)` builds the
    skeleton source (default: one SkeletonSource over the problem; the robot passes its
    tiers). `started` (time.perf_counter()) is when the budget began, if before this call
    (the robot's scene load counts). `stop()`, checked between iterations, ends the search
    early (treetamp.pddlstream: a WildOutput brought facts to plan the skeletons with).
    """
    from dataclasses import replace

    from treetamp.search.export import tree_to_dict
    from treetamp.search.mcts import search
    from treetamp.search.policies import RandomPolicy
    from treetamp.skeleton.generate import generate_skeletons

    check_limits(time_limit, k, seed, max_k=max_k, max_levels=max_levels)
    t0 = time.perf_counter() if started is None else started
    held = ExitStack()
    try:
        generators = held.enter_context(GlobalGenerators(seed))
        budget = held.enter_context(Budget(time_limit, start=t0, clock=time.perf_counter))
        runner = StreamMapRunner(problem, budget, generators)
        decided, extra = decide_real_tests(problem, runner)
        pddl = replace(problem.pddl, init=problem.pddl.init + extra)
        t_eager = time.perf_counter()
        make = skeletons or SkeletonSource
        source = make(problem, pddl, decided, runner.root_facts(), k, max_k, max_levels,
                      max(1.0, time_limit - (t_eager - t0)))
        source.plan_round()
        t_skel = time.perf_counter()
        if policy == "random" or policy is None:
            policy = RandomPolicy()
        elif isinstance(policy, str):
            raise ValueError(f"unknown policy {policy!r}: pass 'random' or a Policy object")
        rng = np.random.default_rng(seed)
        clock = time.monotonic if stop is None else (
            lambda: math.inf if stop() else time.monotonic())
        result = search(source, runner, policy, rng, config or SearchConfig(),
                        time_limit=max(0.0, time_limit - (t_skel - t0)), clock=clock)
        t_end = time.perf_counter()
    finally:
        held.close()
    failures: dict[str, dict[str, int]] = {}
    for (stream, reason), n in sorted(result.failures.items()):
        failures.setdefault(stream, {})[reason] = n
    stats = {"time_s": round(t_end - t0, 4), "skeleton_s": round(t_skel - t_eager, 4),
             "search_s": round(t_end - t_skel, 4), "eager_tests": len(decided),
             "skeletons": source.seen, "planner_calls": source.planner_calls,
             "skeletons_opened": result.skeletons_opened,
             "iterations": result.iterations, "nodes": result.nodes,
             "stream_calls": sum(runner.calls.values()), "calls": dict(sorted(runner.calls.items()))}
    if not result.solved:
        return Solution(False, None, float("inf"), stats, failures, stop_reason=result.stop_reason,
                        tree=lambda: tree_to_dict(result), result=result)
    b = result.bindings
    table = problem.table

    def value(name: str):
        return b[name] if is_placeholder(name) else table.value(name)

    # Removable actions (skeleton/removable.py), checked on every plan: left out where they
    # go without re-planning a motion and there is no world whose motions assumed them
    # (`removable_dropped`); `removable` counts those the returned plan still holds.
    keep, stats["removable"], stats["removable_dropped"] = range(len(result.plan)), 0, 0
    removable = None
    if problem.world is None:
        got = _reduce(problem, pddl, result.skeleton)
        if got is not None and len(got[0]) < len(result.plan):
            keep = got[0]
            stats["removable"], stats["removable_dropped"] = got[2], got[1] - got[2]
        elif got is not None:
            stats["removable"] = got[1]
    else:
        def removable() -> int:
            got = _reduce(problem, pddl, result.skeleton)
            stats["removable"] = got[1] if got is not None else 0
            return stats["removable"]
    plan, cost = [], 0.0
    for i in keep:
        step, _args = result.plan[i]
        plan.append(PlanAction(step.action, tuple(value(a) for a in step.args)))
        cost += runner.action_cost(step, b)
    # The true eager tests' facts too: preconditions may rest on them (a CFree of two real poses).
    facts = [(a.predicate,) + tuple(value(x) for x in a.args) for a in extra]
    for op in result.skeleton.operators:
        if isinstance(op, StreamStep) and not op.negated:
            facts += [(f[0],) + tuple(value(a) for a in f[1:]) for f in op.certified]
    return Solution(True, plan, cost, stats, failures, facts, result.stop_reason,
                    tree=lambda: tree_to_dict(result), result=result, removable=removable)


def _reduce(problem: Problem, pddl, skeleton) -> tuple[tuple[int, ...], int, int] | None:
    """skeleton/removable.reduce, or None when it cannot say."""
    try:
        from treetamp.skeleton.removable import reduce

        return reduce(problem.domain, problem.streams, pddl, skeleton)
    except Exception:  # noqa: BLE001 - advice about a plan never fails the solve
        return None

