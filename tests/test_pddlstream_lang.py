"""PDDLStream's language as its users write it, on small hand-made problems (issue 20 items 3
and 4): undeclared initial facts, or/exists/imply goals and preconditions, numeric facts with
arguments, WildOutput, streams conditioned on action effects, goals that are tests, refusals
up front, and budgets that bound grounding and translation."""
from __future__ import annotations

import time

import pytest

from treetamp import pddlstream as ps
from treetamp.engine import make_problem
from treetamp.errors import InputError
from treetamp.lang.ast import And, Atom, Axiom, Exists, Not, Param
from treetamp.lang.pddl import parse_domain
from treetamp.lang.semantics import FactIndex, Objects, derive
from treetamp.lang.streams import parse_streams
from treetamp.skeleton.instantiate import condition_on_fluents, instantiate

PICK = """
(define (domain pick)
  (:predicates (Block ?b) (AtPose ?b ?p) (Holding ?b) (HandEmpty))
  (:action pick :parameters (?b ?p)
    :precondition (and (Block ?b) (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty)))))
"""


def test_initial_facts_of_undeclared_predicates_are_accepted_with_a_warning():
    init = [("Block", "a"), ("AtPose", "a", 1), ("HandEmpty",), ("AConf", "left", 7), ("AConf", "right", 8)]
    problem = ps.PDDLProblem(PICK, {}, None, {}, init, ("Holding", "a"))
    engine = ps.to_engine(problem)
    assert any("aconf" in w and "2 initial fact" in w for w in engine.warnings)
    assert all(a.predicate != "aconf" for a in engine.pddl.init)
    plan, _, _ = ps.solve(problem, max_time=10, seed=0)
    assert [a.name for a in plan] == ["pick"]
    # the engine's own API stays strict: a misspelt predicate is still an error there
    with pytest.raises(InputError, match="unknown predicate 'aconf'"):
        make_problem(PICK, None, init, ("Holding", "a"), {})
    # and one undeclared predicate keeps one arity
    with pytest.raises(InputError, match="'aconf' is used with 2 and with 1"):
        ps.to_engine(problem._replace(init=init + [("AConf", 3)]))


ADL = """
(define (domain adl)
  (:requirements :strips :adl)
  (:predicates (A) (B) (Goal) (Unachievable) (P ?o) (Q ?o))
  (:action imply-act :parameters () :precondition (imply (A) (B)) :effect (Goal))
  (:action mark :parameters (?o) :precondition (exists (?x) (and (P ?x) (not (Q ?x)))) :effect (Q ?o)))
"""


def test_or_goal_and_imply_precondition_are_planned():
    # Before: K* was given LM-cut for the axioms the translator makes of `or`: exit 34.
    problem = ps.PDDLProblem(ADL, {}, None, {}, [("B",), ("P", 10)], ps.Or(("Goal",), ("Unachievable",)))
    plan, _, _ = ps.solve(problem, max_time=10, seed=0)
    assert [a.name for a in plan] == ["imply-act"]


def test_exists_goal_and_exists_precondition_are_planned():
    goal = ps.Exists(["?o"], ps.And(("Q", "?o"), ("P", "?o")))
    plan, _, _ = ps.solve(ps.PDDLProblem(ADL, {}, None, {}, [("P", 10)], goal), max_time=10, seed=0)
    assert [(a.name, a.args) for a in plan] == [("mark", (10,))]


CARROTS = """
(define (domain carrots)
  (:predicates (Carrot ?c) (Cut ?c0 ?c1 ?c2) (Loc ?l) (AtLoc ?c ?l))
  (:action move :parameters (?c ?l1 ?l2)
    :precondition (and (Carrot ?c) (Loc ?l2) (AtLoc ?c ?l1))
    :effect (and (AtLoc ?c ?l2) (not (AtLoc ?c ?l1))))
  (:action cut :parameters (?l ?c0 ?c1 ?c2)
    :precondition (and (Cut ?c0 ?c1 ?c2) (AtLoc ?c0 ?l))
    :effect (and (AtLoc ?c1 ?l) (AtLoc ?c2 ?l) (not (AtLoc ?c0 ?l)))))
"""
CARROT_STREAMS = """
(define (stream carrots)
  (:stream split :inputs (?c0) :domain (Carrot ?c0) :outputs (?c1 ?c2)
    :certified (and (Carrot ?c1) (Carrot ?c2) (Cut ?c0 ?c1 ?c2))))
"""


def test_a_conjunction_of_exists_goals_grounds_each_on_its_own():
    # PDDLStream's advanced/wild: 8 layers of splits make 255 carrot placeholders; one goal
    # axiom over three exists joined them (255^3) in the translator for minutes.
    locs = ["l0", "l1", "l2"]
    goal = ps.And(*[ps.Exists(["?c"], ps.And(("Loc", loc), ("AtLoc", "?c", loc))) for loc in locs])
    init = [("Carrot", (0.0, 1.0)), ("AtLoc", (0.0, 1.0), "l0")] + [("Loc", loc) for loc in locs]
    stream_map = {"split": ps.from_fn(lambda c: ((c[0], sum(c) / 2), (sum(c) / 2, c[1])))}
    t = time.perf_counter()
    plan, _, _ = ps.solve(ps.PDDLProblem(CARROTS, {}, CARROT_STREAMS, stream_map, init, goal),
                          max_time=20, seed=0)
    assert plan is not None and sorted(a.name for a in plan) == ["cut", "cut", "move", "move"]
    assert time.perf_counter() - t < 10


COSTS = """
(define (domain scan)
  (:requirements :strips :action-costs)
  (:predicates (Room ?r) (Item ?i) (Scanned ?i))
  (:functions (ScanCost ?r ?i))
  (:action scan :parameters (?r ?i) :precondition (and (Room ?r) (Item ?i))
    :effect (and (Scanned ?i) (increase (total-cost) (ScanCost ?r ?i)))))
"""


def test_numeric_facts_with_arguments_give_function_values():
    # Before: make_problem dropped them and every skeleton failed "no value for (scancost ...)".
    init = [("Room", "room0"), ("Item", "table1"), ps.Equal(("ScanCost", "room0", "table1"), 3),
            ps.Equal((ps.TOTAL_COST,), 0)]
    plan, cost, _ = ps.solve(ps.PDDLProblem(COSTS, {}, None, {}, init, ("Scanned", "table1")),
                             max_time=10, seed=0)
    assert [a.name for a in plan] == ["scan"] and cost == 3.0


ROADS = """
(define (domain roads)
  (:predicates (Place ?x) (Road ?x ?t ?y) (At ?x))
  (:action go :parameters (?x ?t ?y) :precondition (and (Road ?x ?t ?y) (At ?x))
    :effect (and (At ?y) (not (At ?x)))))
"""
ROAD_STREAMS = """
(define (stream roads)
  (:stream link :inputs (?x ?y) :domain (and (Place ?x) (Place ?y)) :outputs (?t)
    :certified (Road ?x ?t ?y)))
"""


def test_wild_output_facts_join_the_initial_state():
    # No road from a to c, but asking for one certifies two through a new place m (as
    # discrete_tamp/push's push-target returns a chain of Push facts): planned again with
    # those facts, the plan takes them.
    def link(x, y):
        if (x, y) == ("a", "c"):
            yield ps.WildOutput(facts=[("Road", "a", "t1", "m"), ("Road", "m", "t2", "c"), ("Place", "m")])

    init = [("Place", "a"), ("Place", "c"), ("At", "a")]
    problem = ps.PDDLProblem(ROADS, {}, ROAD_STREAMS, {"link": link}, init, ("At", "c"))
    plan, _, certificate = ps.solve(problem, max_time=10, seed=0)
    assert [(a.name, a.args) for a in plan] == [("go", ("a", "t1", "m")), ("go", ("m", "t2", "c"))]
    assert ("Road", "m", "t2", "c") in certificate.all_facts

    def proposes_actions(x, y):
        yield ps.WildOutput(actions=[("go", ("a", "c"))])
    with pytest.raises(ps.NotSupported, match="actions"):
        ps.solve(problem._replace(stream_map={"link": proposes_actions}), max_time=5, seed=0)


def test_wild_output_values_are_the_outputs():
    problem = ps.PDDLProblem(ROADS, {}, ROAD_STREAMS,
                             {"link": ps.from_list_fn(lambda x, y: ps.WildOutput(values=[("t",)]))},
                             [("Place", "a"), ("Place", "c"), ("At", "a")], ("At", "c"))
    plan, _, _ = ps.solve(problem, max_time=10, seed=0)
    assert [(a.name, a.args) for a in plan] == [("go", ("a", "t", "c"))]


PHONE = """
(define (domain phone)
  (:predicates (Pose ?p) (Conf ?q) (Kin ?q ?p) (AtPose ?b ?p) (AtConf ?q) (Holding ?b)
               (Observable ?p) (Block ?b))
  (:action move :parameters (?q1 ?q2 ?p) :precondition (and (Kin ?q2 ?p) (AtConf ?q1))
    :effect (and (AtConf ?q2) (not (AtConf ?q1))))
  (:action pick :parameters (?b ?p ?q) :precondition (and (Block ?b) (Kin ?q ?p) (AtConf ?q) (AtPose ?b ?p))
    :effect (and (Holding ?b) (not (AtPose ?b ?p))))
  (:action phone :parameters (?p) :precondition (Pose ?p) :effect (Observable ?p)))
"""
PHONE_STREAMS = """
(define (stream phone)
  (:stream inv-kin :inputs (?p) :domain (and (Pose ?p) (Observable ?p)) :outputs (?q)
    :certified (and (Conf ?q) (Kin ?q ?p))))
"""


def test_a_stream_conditioned_on_an_action_effect():
    # inv-kin needs (Observable ?p), which only `phone` makes true: before, instantiation
    # matched its domain on the initial facts and found no plan.
    init = [("Block", "b"), ("Pose", 1), ("AtPose", "b", 1), ("Conf", 0), ("AtConf", 0)]
    problem = ps.PDDLProblem(PHONE, {}, PHONE_STREAMS, {"inv-kin": ps.from_fn(lambda p: (p + 10,))},
                             init, ("Holding", "b"))
    plan, _, _ = ps.solve(problem, max_time=10, seed=0)
    assert [a.name for a in plan] == ["phone", "move", "pick"] or \
        [a.name for a in plan] == ["move", "phone", "pick"]
    domain = parse_domain(PHONE)
    new_domain, streams = condition_on_fluents(domain, parse_streams(PHONE_STREAMS, "<s>", domain))
    assert streams.streams[0].domain == (Atom("pose", ("?p",)),)
    assert "observable" in str(new_domain.action("pick").precondition)


def test_a_conditioned_stream_whose_fact_lacks_the_fluent_variable_is_refused_up_front():
    streams = PHONE_STREAMS.replace("(and (Conf ?q) (Kin ?q ?p))", "(and (Conf ?q) (Kin ?q ?q))")
    problem = ps.PDDLProblem(PHONE, {}, streams, {"inv-kin": ps.from_fn(lambda p: (p,))},
                             [("Pose", 1), ("AtConf", 0)], ("Holding", "b"))
    with pytest.raises(ps.NotSupported, match="inv-kin"):
        ps.to_engine(problem)


STATES = """
(define (domain states)
  (:predicates (State ?s) (Next ?s1 ?s2) (GoalState ?s) (AtState ?s))
  (:action step :parameters (?s1 ?s2) :precondition (and (Next ?s1 ?s2) (AtState ?s1))
    :effect (and (AtState ?s2) (not (AtState ?s1)))))
"""
STATE_STREAMS = """
(define (stream states)
  (:stream forward :inputs (?s1) :domain (State ?s1) :outputs (?s2)
    :certified (and (State ?s2) (Next ?s1 ?s2)))
  (:stream test-goal :inputs (?s) :domain (State ?s) :certified (GoalState ?s)))
"""


def test_a_goal_that_is_a_test_gets_the_plans_past_its_optimistic_states():
    # PDDLStream's rmmp and unfactored: the goal test is optimistically true of every new
    # state, so the goal guard left one plan (one step); the goal holds only after three.
    goal = ps.Exists(["?s"], ps.And(("GoalState", "?s"), ("AtState", "?s")))
    stream_map = {"forward": ps.from_fn(lambda s: (s + 1,)), "test-goal": ps.from_test(lambda s: s == 3)}
    problem = ps.PDDLProblem(STATES, {}, STATE_STREAMS, stream_map, [("State", 0), ("AtState", 0)], goal)
    plan, _, _ = ps.solve(problem, max_time=10, seed=0)
    assert [a.args for a in plan] == [(0, 1), (1, 2), (2, 3)]


def test_the_stream_map_may_name_streams_the_files_do_not_define():
    problem = ps.PDDLProblem(PICK, {}, None, {"collision": lambda *a: False},
                             [("Block", "a"), ("AtPose", "a", 1), ("HandEmpty",)], ("Holding", "a"))
    assert any("'collision'" in w for w in ps.to_engine(problem).warnings)
    assert ps.solve(problem, max_time=10, seed=0).plan is not None


def test_solve_from_pddl_plans_plain_pddl():
    problem = """(define (problem p) (:domain pick) (:objects a p1)
                   (:init (Block a) (AtPose a p1) (HandEmpty)) (:goal (Holding a)))"""
    plan, cost = ps.solve_from_pddl(PICK, problem)
    assert [(a.name, a.args) for a in plan] == [("pick", ("a", "p1"))]


def test_translation_is_bounded_by_the_budget():
    # Five parameters over 40 objects: Fast Downward's grounding enumerates 40^5 tuples (far
    # more than a minute); the solve must still end at its time limit.
    domain = """(define (domain big) (:predicates (P ?x) (Done))
      (:action a :parameters (?a ?b ?c ?d ?e) :precondition (and (P ?a) (P ?b) (P ?c) (P ?d) (P ?e))
        :effect (Done)))"""
    init = [("P", f"o{i}") for i in range(40)]
    t = time.perf_counter()
    solution = ps.solve(ps.PDDLProblem(domain, {}, None, {}, init, ("Done",)), max_time=2, seed=0)
    assert solution.plan is None
    assert time.perf_counter() - t < 3.5


def test_instantiation_stops_at_its_deadline():
    domain = parse_domain(CARROTS)
    streams = parse_streams(CARROT_STREAMS, "<s>", domain)
    problem = make_problem(domain, streams, [("Carrot", "c"), ("AtLoc", "c", "l0"), ("Loc", "l0")],
                           ("AtLoc", "c", "l0"), {"split": lambda c: None}).pddl
    # each layer doubles the carrots: 2^12 - 1 instances in 12 layers
    assert len(instantiate(domain, streams, problem, max_levels=12).instances) == 4095
    late = instantiate(domain, streams, problem, max_levels=12, deadline=time.monotonic())
    assert 2000 <= len(late.instances) < 4095
    # small ones complete whatever the deadline (a cached planner answer needs the same text)
    assert len(instantiate(domain, streams, problem, max_levels=8, deadline=time.monotonic()).instances) == 255


def test_derived_exists_is_decided_per_join_with_the_same_answer():
    # (UnsafePose ?o ?p): some other block stands where ?p collides with it.
    body = Exists((Param("?o2"), Param("?p2")),
                  And((Atom("pose", ("?o", "?p")), Atom("pose", ("?o2", "?p2")),
                       Not(Atom("=", ("?o", "?o2"))), Not(Atom("cfree", ("?p", "?p2"))),
                       Atom("atpose", ("?o2", "?p2")))))
    axiom = Axiom(Atom("unsafe", ("?o", "?p")), (Param("?o"), Param("?p")), body)
    facts = [("pose", o, f"{o}{i}") for o in "abc" for i in range(4)]
    facts += [("atpose", o, f"{o}0") for o in "abc"]
    facts += [("cfree", f"{o}{i}", f"{o2}0") for o in "abc" for i in range(4) for o2 in "abc" if i % 2 == 0]
    objects = Objects([Param(x) for f in facts for x in f[1:]], {})
    got = {f for f in derive((axiom,), FactIndex(facts), objects).all() if f[0] == "unsafe"}
    want = {("unsafe", o, f"{o}{i}") for o in "abc" for i in (1, 3)}
    assert got == want
    memo: dict = {}
    fluent = frozenset({"atpose", "unsafe"})
    assert {f for f in derive((axiom,), FactIndex(facts), objects, memo, fluent).all()
            if f[0] == "unsafe"} == want
    moved = [f for f in facts if f != ("atpose", "c", "c0")] + [("atpose", "c", "c1")]
    again = derive((axiom,), FactIndex(moved), objects, memo, fluent)
    assert again.all() == derive((axiom,), FactIndex(moved), objects).all()
