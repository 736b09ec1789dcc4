"""Blame from a stream's fluents: a step on real inputs that refuses, naming no culprit, is
blamed on the fluent facts it was given (PDDLStream's advanced/fluent example)."""
from __future__ import annotations

from treetamp.engine import make_problem, solve

DOMAIN = """
(define (domain fluent)
  (:requirements :strips)
  (:predicates (Block ?b) (OnTable ?b) (Holding ?b) (Pickable ?b ?t) (Cleanable ?b)
               (Clean ?b) (Cooked ?b))
  (:action pick :parameters (?b ?t)
    :precondition (and (Pickable ?b ?t) (OnTable ?b))
    :effect (and (Holding ?b) (not (OnTable ?b))))
  (:action clean :parameters (?b)
    :precondition (and (Cleanable ?b) (Holding ?b))
    :effect (Clean ?b))
  (:action cook :parameters (?b)
    :precondition (and (Block ?b) (Clean ?b) (Holding ?b))
    :effect (and (Cooked ?b) (not (Clean ?b)))))
"""
STREAMS = """
(define (stream fluent)
  (:stream sample-pickable :inputs (?b) :domain (Block ?b) :fluents (OnTable)
    :outputs (?t) :certified (Pickable ?b ?t))
  (:stream test-cleanable :inputs (?b) :domain (Block ?b) :fluents (OnTable)
    :certified (Cleanable ?b)))
"""


def pickable(b, fluents=()):
    # b1 can be picked only once b2 is off the table; the refusal names nothing
    if any(f[0].lower() == "ontable" and f[1] != b and f[1] == "b2" for f in fluents):
        return None
    return ([0, 1],)


def test_a_refusal_on_real_inputs_blames_the_fluent_facts_it_read():
    init = [("Block", "b1"), ("Block", "b2"), ("OnTable", "b1"), ("OnTable", "b2")]
    problem = make_problem(DOMAIN, STREAMS, init, ("and", ("Clean", "b1"), ("Cooked", "b1")),
                           {"sample-pickable": pickable,
                            "test-cleanable": lambda b, fluents=(): True})
    sol = solve(problem, time_limit=10.0, seed=0)
    assert sol.solved, (sol.stop_reason, sol.failures, sol.stats)
    names = [(a.name, a.args[0]) for a in sol.plan]
    assert names.index(("pick", "b2")) < names.index(("pick", "b1"))
    assert sol.plan[-1].name == "clean"
