"""The engine on hand-made problems: stream kinds as node kinds, tests in preconditions,
costs, fluents, failures, seeds, bad input, and the PDDLStream names."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from treetamp.engine import Function, Generator, ListFn, Sampler, make_problem, solve
from treetamp.errors import InputError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))
import blocks2d  # noqa: E402

# One block, one goal spot chosen by a stream; `place` needs every standing block clear of
# the new pose: a forall/imply over a test (PDDLStream's 2-D place).
DOMAIN = """
(define (domain line)
  (:requirements :strips :negative-preconditions :action-costs)
  (:predicates (Block ?b) (Pose ?b ?p) (AtPose ?b ?p) (Holding ?b) (HandEmpty) (Goal ?b ?p)
               (Clear ?b ?p ?b2 ?p2) (Placed ?b))
  (:functions (Cost ?p))
  (:action pick :parameters (?b ?p)
    :precondition (and (Block ?b) (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty)) (increase (total-cost) 1)))
  (:action place :parameters (?b ?p)
    :precondition (and (Holding ?b) (Goal ?b ?p)
                       (forall (?b2 ?p2) (imply (AtPose ?b2 ?p2) (Clear ?b ?p ?b2 ?p2))))
    :effect (and (AtPose ?b ?p) (HandEmpty) (Placed ?b) (not (Holding ?b))
                 (increase (total-cost) (Cost ?p)))))
"""
STREAMS = """
(define (stream line)
  (:stream spot :inputs (?b) :domain (Block ?b) :outputs (?p)
    :certified (and (Pose ?b ?p) (Goal ?b ?p) (Spot ?p)))
  (:stream clear :inputs (?b ?p ?b2 ?p2) :domain (and (Pose ?b ?p) (Pose ?b2 ?p2))
    :certified (Clear ?b ?p ?b2 ?p2))
  (:function (Cost ?p) (Spot ?p)))
"""


def line_problem(spot, clear=None, cost=lambda p: 2.0 + float(p[0])):
    a, wall = np.array([0.0]), np.array([5.0])
    init = [("Block", "a"), ("Pose", "a", a), ("AtPose", "a", a), ("HandEmpty",),
            ("Pose", "w", wall), ("AtPose", "w", wall)]     # w: a wall, never picked
    clear = clear or (lambda b, p, b2, p2: b == b2 or abs(float(p[0]) - float(p2[0])) >= 1.0)
    return make_problem(DOMAIN, STREAMS, init, ("Placed", "a"),
                        {"spot": spot, "clear": clear, "cost": cost})


def test_generator_draws_until_the_forall_test_passes():
    draws = iter([5.2, 4.5, 5.8, 8.0, 9.0])

    def spot(b):                       # a generator function: a continuous decision
        for x in draws:
            yield (np.array([x]),)

    sol = solve(line_problem(spot), seed=0, time_limit=10)
    assert sol.solved
    assert [a.name for a in sol.plan] == ["pick", "place"]
    place = sol.plan[1]
    assert place.args[0] == "a" and float(place.args[1][0]) == 8.0
    assert sol.failures["clear"]["false"] >= 3          # 5.2, 4.5, 5.8 are next to the wall
    assert sol.cost == pytest.approx(1.0 + 10.0)        # the real (Cost ?p) once bound
    assert any(f[0] == "goal" and f[2] is place.args[1] for f in sol.facts)


def test_exhausted_generator_and_failing_calls_end_with_reasons_not_crashes():
    def spot(b):
        yield (np.array([5.0]),)

    def clear(b, p, b2, p2):
        if b2 == "w":
            raise RuntimeError("sensor offline")
        return True

    sol = solve(line_problem(Generator(spot), clear=clear), seed=0, time_limit=5)
    assert not sol.solved and sol.stop_reason == "exhausted"
    assert set(sol.failures["clear"]) == {"error"}
    # 4 eager calls on the real poses, then one per drawn pose (the failure is memoised too)
    assert sol.stats["eager_tests"] == 4 and sol.stats["calls"]["clear"] == 5
    assert sol.failures["spot"]["exhausted"] >= 1


def test_sampler_gets_the_policy_seed_and_same_seed_same_plan():
    def spot(b, seed):
        return (np.array([6.0 + 4.0 * float(seed[0])]),)

    plans = [solve(line_problem(Sampler(spot, dim=1)), seed=s, time_limit=5).plan for s in (3, 3, 4)]
    x = [float(p[1][1][1][0]) for p in plans]
    assert x[0] == x[1] != x[2]
    assert all(6.0 <= v <= 10.0 for v in x)


def test_list_function_is_a_discrete_decision_over_its_list():
    def spots(b):
        return [(np.array([5.5]),), (np.array([4.5]),), (np.array([7.0]),)]

    sol = solve(line_problem(ListFn(spots)), seed=0, time_limit=5)
    assert sol.solved and float(sol.plan[1].args[1][0]) == 7.0
    assert sol.stats["calls"]["spot"] == 1               # the list is asked once per inputs
    assert sol.failures.get("clear", {}).get("false", 0) <= 2


def test_function_returning_none_is_a_failed_step():
    sol = solve(line_problem(Function(lambda b: None)), seed=0, time_limit=5)
    assert not sol.solved and set(sol.failures["spot"]) == {"none"}
    assert sol.stats["calls"]["spot"] == 1


def test_blocks2d_moves_the_block_out_of_the_goal_region_first():
    prob, blocks, goal_blocks = blocks2d.problem("blocked", 0)
    sol = solve(prob, seed=0, time_limit=60)
    assert sol.solved
    assert blocks2d.replay(sol.plan, blocks, goal_blocks) == []
    picks = [a.args[0] for a in sol.plan if a.name == "pick"]
    assert picks[0] == "b" and "a" in picks
    assert sol.failures["cfree"]["false"] >= 1          # the negated derived Occupied at work


def test_blocks2d_tight_two_blocks_and_fluents_reach_the_motion_stream():
    seen = []
    prob, blocks, goal_blocks = blocks2d.problem("tight", 1)
    inner = prob.stream_map["plan-motion"]
    prob.stream_map["plan-motion"] = Function(
        lambda q1, q2, fluents: seen.append(fluents) or inner.fn(q1, q2, fluents=fluents), fluents=True)
    sol = solve(prob, seed=1, time_limit=30)
    assert sol.solved and blocks2d.replay(sol.plan, blocks, goal_blocks) == []
    assert any(f[0] == "holding" for fl in seen for f in fl)
    assert all(f[0] in ("atpose", "holding") for fl in seen for f in fl)
    assert sol.cost == pytest.approx(sum(blocks2d.distance(a.args[0], a.args[2]) for a in sol.plan
                                         if a.name == "move") + 4)


def test_bad_input_names_what_is_wrong():
    with pytest.raises(InputError, match="no entry for 'clear'"):
        make_problem(DOMAIN, STREAMS, [("Block", "a")], ("Placed", "a"), {"spot": lambda b: None,
                                                                           "cost": lambda p: 1})
    with pytest.raises(InputError, match="unknown predicate 'blok'"):
        make_problem(DOMAIN, STREAMS, [("Blok", "a")], ("Placed", "a"),
                     {"spot": lambda b: None, "clear": lambda *a: True, "cost": lambda p: 1})
    with pytest.raises(InputError, match="takes 1 arguments"):
        make_problem(DOMAIN, STREAMS, [("Block", "a", "b")], ("Placed", "a"),
                     {"spot": lambda b: None, "clear": lambda *a: True, "cost": lambda p: 1})
    with pytest.raises(InputError, match="not bound by an exists"):
        make_problem(DOMAIN, STREAMS, [], ("Placed", "?x"),
                     {"spot": lambda b: None, "clear": lambda *a: True, "cost": lambda p: 1})
    with pytest.raises(InputError) as err:
        make_problem(DOMAIN.replace("(:action pick", "(:action pick :bogus"), STREAMS, [], ("Placed", "a"), {})
    assert err.value.line > 0


def test_pddlstream_names_and_return_value():
    from treetamp import pddlstream as ps

    def spot(b):
        yield ps.Output(np.array([9.0]))

    init = [("Block", "a"), ("Pose", "a", np.array([0.0])), ("HandEmpty",)]
    init.append(("AtPose", "a", init[1][2]))
    prob = ps.PDDLProblem(DOMAIN, {}, STREAMS, {"spot": ps.from_gen_fn(spot),
                                               "clear": ps.from_test(ps.negate_test(lambda *a: False)),
                                               "cost": ps.fn_from_constant(3)},
                          init, ps.And(("Placed", "a")))
    plan, cost, certificate = ps.solve(prob, max_time=5, algorithm="focused", unit_costs=False, seed=0)
    assert [name for name, _ in plan] == ["pick", "place"] and cost == 4.0
    assert isinstance(plan[0], ps.Action) and plan[1].args[0] == "a"
    assert certificate.all_facts
    with pytest.raises(ps.NotSupported, match="temporal"):
        ps.solve(ps.PDDLProblem("(define (domain d) (:durative-action x))", {}, None, {}, [], ("p",)))
    with pytest.raises(ps.NotSupported, match="debug"):
        ps.solve(ps.PDDLProblem(DOMAIN, {}, STREAMS, "debug", [], ("Placed", "a")))


def test_pddlstream_takes_several_stream_files():
    from treetamp import pddlstream as ps

    first, second = STREAMS.split("  (:stream clear")
    second = "(define (stream more)\n  (:stream clear" + second
    first = first + ")"

    def spot(b):
        yield (np.array([9.0]),)

    init = [("Block", "a"), ("Pose", "a", np.array([0.0])), ("HandEmpty",)]
    init.append(("AtPose", "a", init[1][2]))
    prob = ps.PDDLProblem(DOMAIN, {}, [first, second],
                          {"spot": ps.from_gen_fn(spot), "clear": ps.from_test(lambda *a: True),
                           "cost": ps.fn_from_constant(3)}, init, ("Placed", "a"))
    plan, cost, _ = ps.solve(prob, max_time=5, seed=0)
    assert [name for name, _ in plan] == ["pick", "place"]
    with pytest.raises(InputError, match="defined in two stream files"):
        ps.solve(ps.PDDLProblem(DOMAIN, {}, [STREAMS, STREAMS], {}, init, ("Placed", "a")))
