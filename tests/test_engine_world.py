"""The engine with a world: restored before every step, changed by actions; typed failures,
streams that take the rng, unmemoised calls, motion costs, list choices shown as values."""
from __future__ import annotations

import numpy as np

from treetamp.engine import Failed, Function, ListFn, Sampler, make_problem, solve

DOMAIN = """
(define (domain lamp)
  (:requirements :strips :action-costs)
  (:predicates (Switch ?s) (Setting ?s ?v) (Lit ?s) (Checked ?s ?v))
  (:action turn :parameters (?s ?v)
    :precondition (and (Switch ?s) (Setting ?s ?v) (Checked ?s ?v))
    :effect (and (Lit ?s) (increase (total-cost) 1))))
"""
STREAMS = """
(define (stream lamp)
  (:stream pick-setting :inputs (?s) :domain (Switch ?s) :outputs (?v) :certified (Setting ?s ?v))
  (:stream check :inputs (?s ?v) :domain (Setting ?s ?v) :outputs (?r)
    :certified (Checked ?s ?v)))
"""


class World:
    """A toy simulator: a dict, saved and restored by copies."""

    def __init__(self):
        self.state = {"turned": [], "restores": 0}

    def save(self):
        return dict(self.state, turned=list(self.state["turned"]))

    def restore(self, token):
        self.state = dict(token, turned=list(token["turned"]), restores=self.state["restores"] + 1)


def test_actions_change_the_world_and_list_choices_are_values():
    world = World()
    seen = []

    def check(s, v, rng):
        seen.append((v, rng is not None, list(world.state["turned"])))
        return Failed("too-dim", f"{v} lumens") if v != "bright" else ("ok",)

    def turn(s, v):
        world.state["turned"].append(v)

    prob = make_problem(DOMAIN, STREAMS, [("Switch", "s1")], ("Lit", "s1"),
                        {"pick-setting": ListFn(lambda s: ["dim", "medium", "bright"]),
                         "check": Function(check, rng=True, memo=False, cost=lambda r: 2.5)},
                        world=world, actions={"turn": turn}, motion_cost="streams")
    sol = solve(prob, seed=0, time_limit=5)
    assert sol.solved and sol.plan[0].args == ("s1", "bright")
    assert world.state["restores"] > 0
    assert all(has_rng and turned == [] for _, has_rng, turned in seen)   # restored each time
    assert set(sol.failures.get("check", {"too-dim": 0})) == {"too-dim"}
    assert all(v == "bright" or not ok for v, ok in [(v, False) for v, _, _ in seen])
    decisions = [n.decision for n in sol.result.root.walk() if n.kind == "transition"]
    assert set(decisions) <= {"dim", "medium", "bright"}                # values, not indices
    assert sol.result.value > 1.0


def test_unhashable_list_choices_are_offered_as_indices_and_a_sampler_maps_the_seed():
    arrays = [np.array([0.1]), np.array([0.9])]
    prob = make_problem(DOMAIN, STREAMS, [("Switch", "s1")], ("Lit", "s1"),
                        {"pick-setting": ListFn(lambda s: [(a,) for a in arrays]),
                         "check": Function(lambda s, v: ("ok",) if v[0] > 0.5 else None)})
    sol = solve(prob, seed=1, time_limit=5)
    assert sol.solved and sol.plan[0].args[1] is arrays[1]
    prob = make_problem(DOMAIN, STREAMS, [("Switch", "s1")], ("Lit", "s1"),
                        {"pick-setting": Sampler(lambda s, seed: (float(seed[0]),), dim=1),
                         "check": Function(lambda s, v: ("ok",) if v > 0.8 else None)})
    sol = solve(prob, seed=2, time_limit=5)
    assert sol.solved and sol.plan[0].args[1] > 0.8
    assert set(sol.failures.get("check", {"none": 0})) == {"none"}


def test_a_world_action_that_fails_is_that_steps_failure():
    world = World()
    prob = make_problem(DOMAIN, STREAMS, [("Switch", "s1")], ("Lit", "s1"),
                        {"pick-setting": ListFn(lambda s: ["on"]), "check": lambda s, v: ("ok",)},
                        world=world, actions={"turn": lambda s, v: Failed("stuck", "the switch jams")})
    sol = solve(prob, seed=0, time_limit=5)
    # a world update may be retried (it is not declared deterministic), then the branch dies
    assert not sol.solved and set(sol.failures) == {"turn"} and set(sol.failures["turn"]) == {"stuck"}
