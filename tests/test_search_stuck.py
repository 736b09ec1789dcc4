"""Stuck steps (search/stuck.py): a sampled step on an object where it stands that never
gets through is refuted for any samples, and the skeleton source plans without it."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from treetamp.engine import Generator, make_problem
from treetamp.engine.skeletons import SkeletonSource
from treetamp.search.blameplan import Refutation, matches, refutations_in, stuck_pattern
from treetamp.search.stuck import STUCK_AFTER, StuckBook
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

IK = StreamStep("inverse-kinematics", ("box4", "p-box4", "#g0", "#q0"), ("#a0",))
PATTERN = Refutation("inverse-kinematics", ("box4", "p-box4", "?", "?"))
WALL = SimpleNamespace(culprits=())                      # the arm in a table: nobody to blame
BOX = SimpleNamespace(culprits=("box11", "p-box11"))     # a box in the way: blame's business


def test_the_pattern_is_over_the_samples_of_a_step_on_an_object_where_it_stands():
    assert stuck_pattern(IK) == PATTERN
    assert stuck_pattern(StreamStep("ik", ("box4", "#p0", "#g0"), ("#a0",))) is None     # one real input
    assert stuck_pattern(StreamStep("grasp", ("box4", "p-box4"), ("#g0",))) is None      # no sample
    assert stuck_pattern(StreamStep("cfree", ("box4", "p-box4", "#p0"), ())) is None     # a test
    assert matches(PATTERN, "inverse-kinematics", ("box4", "p-box4", "#g7", "#q3"))
    assert not matches(PATTERN, "inverse-kinematics", ("box5", "p-box4", "#g7", "#q3"))
    assert not matches(PATTERN, "inverse-kinematics-place", ("box4", "p-box4", "#g7", "#q3"))
    sk = Skeleton((ActionStep("pick", ("box4", "p-box4", "#g0", "#q0", "#a0")),),
                  (IK, ActionStep("pick", ("box4", "p-box4", "#g0", "#q0", "#a0"))))
    assert PATTERN in refutations_in(sk)


def test_a_step_is_stuck_at_its_failure_number_stuck_after_and_only_then():
    book = StuckBook(goal_objects=("box0", "table1"))
    got = [book.ran(IK, WALL) for _ in range(STUCK_AFTER + 5)]
    assert got[STUCK_AFTER - 1] == PATTERN
    assert all(g is None for i, g in enumerate(got) if i != STUCK_AFTER - 1)
    assert book.stuck == {PATTERN}


def test_a_pass_a_culprit_or_the_goal_keep_a_step_from_being_stuck():
    passed = StuckBook()
    passed.ran(IK, None)                                   # it got through once
    assert all(passed.ran(IK, WALL) is None for _ in range(2 * STUCK_AFTER))
    blamed = StuckBook()
    assert all(blamed.ran(IK, BOX) is None for _ in range(2 * STUCK_AFTER))
    target = StuckBook(goal_objects=("box4",))             # the goal names it: never given up
    assert all(target.ran(IK, WALL) is None for _ in range(2 * STUCK_AFTER))


DOMAIN = """
(define (domain reach)
  (:requirements :strips)
  (:predicates (Block ?b) (Pose ?b ?p) (AtPose ?b ?p) (Grasp ?b ?g) (Kin ?b ?p ?g ?q)
               (Holding ?b) (HandEmpty))
  (:action pick :parameters (?b ?p ?g ?q)
    :precondition (and (AtPose ?b ?p) (Kin ?b ?p ?g ?q) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty)))))
"""
STREAMS = """
(define (stream reach)
  (:stream grasp :inputs (?b) :domain (Block ?b) :outputs (?g) :certified (Grasp ?b ?g))
  (:stream ik :inputs (?b ?p ?g) :domain (and (Pose ?b ?p) (Grasp ?b ?g)) :outputs (?q)
    :certified (Kin ?b ?p ?g ?q)))
"""


def _either_block():
    def grasp(b):
        yield (np.array([0.0]),)

    def ik(b, p, g):
        yield (np.array([1.0]),)

    init = [("HandEmpty",)]
    for b in ("a", "c"):
        init += [("Block", b), ("Pose", b, "p" + b), ("AtPose", b, "p" + b)]
    return make_problem(DOMAIN, STREAMS, init, ("or", ("Holding", "a"), ("Holding", "c")),
                        {"grasp": Generator(grasp), "ik": Generator(ik)})


def _picked(src: SkeletonSource) -> set[str]:
    src.plan_round()
    return {op.inputs[0] for sk in list(src) for op in sk.operators
            if isinstance(op, StreamStep) and op.stream == "ik"}


def test_the_source_plans_without_a_stuck_step_on_any_sample(monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    prob = _either_block()
    assert _picked(SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 20, 8, 60.0)) == {"a", "c"}
    src = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 20, 8, 60.0)
    src.note_refuted({Refutation("ik", ("a", "pa", "?"))})
    assert _picked(src) == {"c"}
