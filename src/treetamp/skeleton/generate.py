"""Top-k skeletons: instantiate optimistically, ask K* for plans, keep K distinct loopless ones."""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Collection, Iterator

from treetamp.lang.ast import And, Atom, Domain, Problem, StreamFile
from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl
from treetamp.skeleton.goalform import (GUARD_MAX_PARTS, bound_foralls, goal_tests, guard_goal,
                                        needs_blind, real_reading, used_axioms)
from treetamp.skeleton.instantiate import SMALL, condition_on_fluents, instantiate, optimistic_problem
from treetamp.skeleton.kstar import DEFAULT_HEURISTIC, PlannerError, PlannerTimeout, one_plan, top_k
from treetamp.skeleton.plaingoal import plain_goal
from treetamp.skeleton.plans import Rejected, SkeletonBuilder
from treetamp.skeleton.types import Skeleton

PROBLEM_NAME = "treetamp-skeletons"


@dataclass
class SkeletonReport:
    skeletons: list[Skeleton]
    planner_calls: int = 0
    plans_seen: int = 0
    rejected: Counter = field(default_factory=Counter)
    exhausted: bool = False
    planner_exhausted: bool = False      # K* itself returned fewer plans than asked
    satisficed: bool = False             # answered by the satisficing search's one plan
    instances: int = 0
    levels: int = 0
    time_s: float = 0.0
    rest: Iterator[Skeleton] | None = None   # lazy: the skeletons not built yet


def generate_skeletons(domain: Domain, streams: StreamFile, problem: Problem, k: int = 10,
                       max_levels: int = 8, max_ask: int = 2000, timeout_s: float = 60.0,
                       decided: Collection[tuple[str, tuple[str, ...]]] = (),
                       cheapest_only: bool = False, lazy: bool = False) -> SkeletonReport:
    """The K cheapest distinct, loopless skeletons (fewer when the plan space runs out).

    `lazy` (a goal with no test, rmmp's GoalState): only the first skeleton is built; the
    others come from `report.rest`, an iterator that replays K*'s plans as it is pulled.

    Top-k planners return the same skeleton under other placeholder names and the same plan
    with loops inserted, so we ask for more plans (doubling) until K survive.
    """
    start = time.perf_counter()
    domain, streams = condition_on_fluents(domain, streams)
    opt = instantiate(domain, streams, problem, max_levels=max_levels, decided=decided,
                      deadline=time.monotonic() + timeout_s)
    _in_time(opt, timeout_s, start)
    constants = {t.name: v for t, v in problem.numeric_init if not t.args}
    # Axioms nothing needs are dropped for the planner and the replay alike: deriving an
    # unused (On ?o ?s) in every replayed state was a third of a pick problem's skeleton time.
    replayed = used_axioms(domain, problem.goal)
    report = SkeletonReport([], instances=len(opt.instances), levels=opt.levels)
    oproblem = optimistic_problem(problem, opt)
    # The planner's goal, when it has many facts: derived atoms the optimistic facts pin down
    # become plain facts, so the axioms can go and LM-cut plans (skeleton/plaingoal.py); blind()
    # does not reach plans that long. A small goal keeps its derived atoms and the guard of
    # one derived goal atom (guard_goal): blind() answers such plans quickly, where LM-cut with
    # the guard split per fact took distractors' K* from 9 to 22 s.
    bound = bound_foralls(domain, streams)
    big = isinstance(problem.goal, And) and len(problem.goal.parts) > GUARD_MAX_PARTS
    pproblem = plain_goal(bound, oproblem) if big else oproblem
    planned = used_axioms(bound, pproblem.goal)
    tests = goal_tests(replayed, streams, problem.goal)
    space = _ask_space(report, guard_goal(planned, pproblem), SkeletonBuilder(replayed, streams, problem, opt),
                       constants, k, max_ask, timeout_s, start, satisficing_first=cheapest_only)
    if lazy and not tests:
        # The first skeleton now, the rest as the caller pulls them (report.rest); the counts
        # in the report are final once it is exhausted.
        first = next(space, None)
        report.skeletons = [first] if first is not None else []
        report.rest = space if first is not None else None
        report.time_s = time.perf_counter() - start
        return report
    for _ in space:
        pass
    if report.planner_exhausted and len(report.skeletons) < k and tests:
        # The goal is a test (rmmp's GoalState, unfactored's SatisfiesGoal): optimistically
        # true after the first move, so the guard and the early-goal rule left one plan. Asked
        # again with the tests' real facts only in the guard, the plans that pass through
        # optimistic goal states come too (the test may fail there).
        goal, axioms, facts, arities = real_reading(replayed.axioms, problem.goal, tests, opt)
        relaxed = replace(replayed, axioms=replayed.axioms + axioms,
                          predicates={**replayed.predicates, **arities})
        strict = list(report.skeletons)
        builder = SkeletonBuilder(relaxed, streams, problem, opt, early_goal=goal, early_facts=facts)
        builder.seen = {tuple(map(str, sk.operators)) for sk in strict}
        planned = used_axioms(bound, problem.goal)
        guarded = guard_goal(replace(planned, axioms=planned.axioms + axioms,
                                     predicates={**planned.predicates, **arities}),
                             replace(oproblem, init=oproblem.init + tuple(Atom(f[0], f[1:]) for f in facts)),
                             guard=goal)
        for _ in _ask_space(report, guarded, builder, constants, k - len(strict), max_ask, timeout_s, start):
            pass
        report.skeletons = strict + [replace(sk, index=len(strict) + i)
                                     for i, sk in enumerate(report.skeletons)]
    report.time_s = time.perf_counter() - start
    return report


def _in_time(opt, timeout_s: float, start: float) -> None:
    """PlannerTimeout when the budget is spent and the optimistic problem is large: writing
    it out (1 s for unfactored's 20,000 instances) and replaying plans would overrun it. A
    small one goes on (milliseconds), so a cached answer is still served."""
    if len(opt.instances) >= SMALL and time.perf_counter() - start >= timeout_s:
        raise PlannerTimeout("no time left for the top-k planner")


def _ask_space(report: SkeletonReport, guarded: tuple[Domain, Problem], builder: SkeletonBuilder,
               constants: dict, k: int, max_ask: int, timeout_s: float, start: float,
               satisficing_first: bool = False) -> Iterator[Skeleton]:
    """Ask K* for plans of the guarded problem, doubling, until k skeletons survive the
    builder or the space runs out; the report gets the skeletons and the counts once an
    answer is replayed to its end.

    A generator of the skeletons as they are built (a doubled answer yields only those an
    earlier answer did not): a caller that wants one skeleton now and the rest when the
    search asks (engine/skeletons.py) stops pulling. A sorting plan of 20 boxes (~80
    actions) takes ~30 ms to replay and order, and the search opened 1-2 of K*'s 10.

    `satisficing_first` (only the cheapest plans are wanted: a targeted question): the
    satisficing search is asked first, and its plan is the answer when it is longer than
    TARGETED_PLAN_MAX actions. A conjunction of independent parts (clutter of 18: six
    targets, each behind its own boxes) makes K*'s A* close every interleaving of the parts
    before it reaches the cost of any plan (LM-cut h = 36, plans cost 48: f = 42 after 64 s,
    and no answer in 90 s); the satisficing search answers in 0.1 s with a 48-action plan.
    A short plan goes to K* as before (its top k: which of two boxes first, ...)."""
    names = NameMap()
    gdomain, gproblem = guarded
    # The planner never sees a problem's name (output.sas has none): one fixed name lets the
    # scenes of a family that pose the same problem share plancache entries.
    dom_text = domain_to_pddl(gdomain, names, constants)
    prob_text = problem_to_pddl(replace(gproblem, name=PROBLEM_NAME), gdomain, names)
    _in_time(builder.opt, timeout_s, start)
    ask = max(k, 1)
    heuristic = "blind()" if needs_blind(gdomain) else DEFAULT_HEURISTIC
    replay_cache = builder.replay_cache
    first = None
    if satisficing_first:
        first = one_plan(dom_text, prob_text, timeout_s=timeout_s - (time.perf_counter() - start))
    # No plan at all (the satisficing search ran out of space): K* has none either, and
    # proving it took A* 74 s on clutter18-0-001's "every blocker" question once a blocker
    # nobody can take was refuted (search/stuck.py).
    satisficed = first is not None and (first.exhausted or (
        bool(first.plans) and len(first.plans[0].actions) > TARGETED_PLAN_MAX))
    # Each doubled answer starts again from the cheapest plan: counts and duplicates are
    # per answer, on top of what the report had before this space.
    seen0, rejected0, plans0 = set(builder.seen), Counter(report.rejected), report.plans_seen
    given: set[tuple[str, ...]] = set()
    while True:
        try:
            # The budget bounds the translation too (kstar: PlannerTimeout past it).
            result = first if satisficed else top_k(
                dom_text, prob_text, ask, heuristic=heuristic,
                timeout_s=timeout_s - (time.perf_counter() - start))
        except PlannerTimeout:
            raise
        except PlannerError as exc:
            # Exit 34, "unsupported": the translator made axioms that needs_blind did not
            # foresee (a forall it compiled away); the same question with blind() is answered.
            if heuristic == "blind()" or "(exit 34)" not in str(exc):
                raise
            heuristic = "blind()"
            continue
        report.planner_calls += 1
        # A fresh builder per answer (its duplicate set), the replayed states kept.
        builder = SkeletonBuilder(builder.domain, builder.streams, builder.problem, builder.opt,
                                  builder.early_goal, builder.early_facts)
        builder.replay_cache, builder.seen = replay_cache, set(seen0)
        found: list[Skeleton] = []
        rejected: Counter = Counter()
        last_new = -1
        large = len(builder.opt.instances) >= SMALL
        for i, plan in enumerate(result.plans):
            if large and time.perf_counter() - start >= timeout_s:
                break            # the replays of a large problem would overrun the budget
            actions = [tuple(names.reverse(x) for x in a) for a in plan.actions]
            out = builder.build(actions, plan.cost, len(found))
            if isinstance(out, Rejected):
                rejected[out.reason] += 1
            else:
                found.append(out)
                last_new = i
                key = tuple(map(str, out.operators))
                if key not in given:
                    given.add(key)
                    yield out
                if len(found) == k:
                    break
        # Past the loopless plans, K* only returns loops of them. Plans come cheapest first,
        # so when the second half of the answer added no skeleton, asking for twice as many
        # would not either: take the space as exhausted.
        stalled = len(result.plans) >= 2 * (last_new + 1)
        report.skeletons, report.rejected = found, rejected0 + rejected
        report.plans_seen = plans0 + len(result.plans)
        report.exhausted = result.exhausted or stalled
        report.planner_exhausted = result.exhausted
        report.satisficed = report.satisficed or satisficed
        if len(found) >= k or report.exhausted or ask >= max_ask or satisficed:
            return
        ask = min(ask * 2, max_ask)


# A targeted question whose satisficing plan is longer than this is answered by that plan
# alone (see _ask_space); rearrange's pocket (12 actions) and clutter of 6 (16) go to K*.
TARGETED_PLAN_MAX = 16
