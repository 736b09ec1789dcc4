"""Derived goal atoms that the optimistic facts pin to one grounding reach K* as plain facts."""
from __future__ import annotations

from treetamp.lang.ast import And, Atom, Problem
from treetamp.lang.pddl import parse_domain
from treetamp.skeleton.plaingoal import plain_goal

DOMAIN = """
(define (domain d)
  (:predicates (Supported ?o ?p ?s) (AtPose ?o ?p) (Holding ?o) (On ?o ?s))
  (:derived (On ?o ?s) (exists (?p) (and (Supported ?o ?p ?s) (AtPose ?o ?p))))
  (:action place :parameters (?o ?p) :precondition (Holding ?o)
    :effect (and (AtPose ?o ?p) (not (Holding ?o)))))
"""


def problem(init: list[tuple[str, ...]], goal) -> Problem:
    return Problem("p", "d", (), tuple(Atom(f[0], f[1:]) for f in init), (), goal, None, "<p>")


def test_a_goal_on_a_region_with_one_placement_is_that_pose():
    d = parse_domain(DOMAIN)
    p = problem([("supported", "b0", "#p0", "red"), ("supported", "b1", "#p1", "blue"),
                 ("supported", "b0", "p-b0", "table")],
                And((Atom("on", ("b0", "red")), Atom("on", ("b1", "blue")), Atom("holding", ("b2",)))))
    got = plain_goal(d, p).goal
    assert got == And((Atom("atpose", ("b0", "#p0")), Atom("atpose", ("b1", "#p1")),
                       Atom("holding", ("b2",))))


def test_two_groundings_or_none_keep_the_derived_atom():
    d = parse_domain(DOMAIN)
    # On table: the initial pose and a sampled one both stand there; On shelf: none does.
    p = problem([("supported", "b0", "#p0", "table"), ("supported", "b0", "p-b0", "table")],
                And((Atom("on", ("b0", "table")), Atom("on", ("b0", "shelf")))))
    assert plain_goal(d, p) is p


def test_a_static_body_atom_that_actions_change_is_not_static():
    # AtPose is changed by place: a body of fluent atoms only is never pinned by the facts.
    text = DOMAIN.replace("(exists (?p) (and (Supported ?o ?p ?s) (AtPose ?o ?p)))",
                          "(exists (?p) (AtPose ?o ?p))")
    d = parse_domain(text)
    p = problem([("atpose", "b0", "#p0")], And((Atom("on", ("b0", "red")),)))
    assert plain_goal(d, p) is p
