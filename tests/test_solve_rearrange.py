"""End to end: rearrangement scenes solved in the simulator and replayed by the validator
(every motion with the box in the hand, every goal fact at the end, no box floating,
sunk or interpenetrating)."""
from __future__ import annotations

import pytest

from treetamp.planner import solve
from treetamp.world.generate import generate_scenes
from treetamp.world.goals import parse_goal


def _names(r):
    return [(a["name"], a["args"][0]) for a in r.plan if a["name"] in ("pick", "place")]


def test_the_box_in_front_is_moved_first_and_the_target_set_on_the_plate():
    r = solve("pocket-demo", policy="learned", seed=0, time_limit=60)
    assert r.solved and r.validated, r.problems
    moves = _names(r)
    assert moves[0] == ("pick", "box1") and moves[1] == ("place", "box1")
    assert moves[-2:] == [("pick", "box0"), ("place", "box0")]
    assert r.stats["skeletons_opened"] >= 2        # the pick-only skeleton first, in vain
    # The pick-only attempt failed on box1 in the hand's way: that is what opened the rest.
    assert "sample-grasp" in r.failure


@pytest.mark.parametrize("family,policy", [("place", "random"), ("rearrange", "random"),
                                           ("packing", "learned")])
def test_generated_scenes_are_solved_and_validated(family, policy):
    specs = generate_scenes(family, 6, 11)
    if family == "packing":
        specs = [s for s in specs if len(parse_goal(s.goal)) == 3][:1]
        assert specs, "a three-box packing scene among the first six"
    spec = specs[0]
    r = solve(spec, policy=policy, seed=0, time_limit=60)
    assert r.solved and r.validated, (spec.name, r.problems, r.failure)
    placed = {box for name, box in _names(r) if name == "place"}
    assert {f[1] for f in parse_goal(spec.goal) if f[0] == "on"} <= placed


def test_the_same_seed_gives_the_same_rearrangement_plan():
    a = solve("pocket-demo", policy="random", seed=3, time_limit=60)
    b = solve("pocket-demo", policy="random", seed=3, time_limit=60)
    assert a.solved and a.plan == b.plan and a.stats["iterations"] == b.stats["iterations"]
