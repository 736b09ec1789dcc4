"""Putting a box back (goal (AtPose B p-B), the nonmonotonic family; issue 22 items 2 and 4).

A put-back picks a box up twice at one pose and sets it down twice: with one IK and one arm
motion fact for picking and placing, every such plan set the box down with the motion of
its first pick and was refused as stale-motion. The put-back extension
(data/putback_*.pddl) gives placing its own facts; a box carried to `p-B` goes where the
scene put it.
"""
from __future__ import annotations

import numpy as np

from treetamp.planner import solve
from treetamp.search.blame import BlameBook
from treetamp.search.interfaces import Failure
from treetamp.search.nodes import Node
from treetamp.streams.place import PlaceStreams
from treetamp.tasks.build import robot_problem
from treetamp.tasks.robot import Robot, has_putback
from treetamp.tasks.task import get_task
from treetamp.world.scenario import load_scenario_text
from treetamp.world.sim import World
from treetamp.world.types import Placement

from tests.test_blame import _probe_tree

# generate nonmonotonic --size 1 --seed 1, scene 000: box1 stands in front of box0's only
# graspable faces; box0 to tray1, box1 back where it was.
SCENE = """\
name: nonmonotonic1-1-000
family: nonmonotonic
robot: {base: [-4.244, 0.502, 1.412]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.51, 1.09, 0.64]}
  - {name: table2, center: [-2.299, -0.178], size: [0.82, 0.78, 0.72]}
obstacles: []
boxes:
  - {name: box0, on: table1, pose: [-0.216, -0.432, 1.571], size: [0.059, 0.089, 0.125]}
  - {name: box1, on: table1, pose: [-0.216, -0.496, -1.571], size: [0.047, 0.051, 0.143]}
regions:
  - {name: tray1, on: table2, center: [-2.439, -0.35], size: [0.163, 0.163]}
goal: (and (On box0 tray1) (AtPose box1 p-box1))
"""


def _spec():
    return load_scenario_text(SCENE, "<nonmonotonic>")


def test_put_back_sets_down_with_motions_of_its_own():
    from treetamp.skeleton.generate import generate_skeletons

    spec = _spec()
    assert has_putback(spec)
    with World(spec) as w:
        rp = robot_problem(spec, get_task("pick"), Robot(w, PlaceStreams(w), spec))
        pddl = rp.parse(rp.tiers[-1])
        rep = generate_skeletons(rp.problem.domain, rp.problem.streams, pddl, k=4)
    back = [sk for sk in rep.skeletons
            if any(a.action == "place" and a.args[:2] == ("box1", "p-box1") for a in sk.actions)]
    assert back, "no skeleton puts box1 back"
    for sk in back:
        made = {o.outputs[0]: o.stream for o in sk.operators if hasattr(o, "stream") and o.outputs}
        picks = [a.args[4:6] for a in sk.actions if a.action == "pick"]
        for a in sk.actions:
            if a.action == "place":
                # its joints and motion are made for setting down, never a pick's
                assert made[a.args[4]] == "inverse-kinematics-place"
                assert made[a.args[5]] == "move-holding-arm"
                assert a.args[4:6] not in picks


def test_carried_to_its_initial_pose_the_box_goes_where_the_scene_put_it():
    spec = _spec()
    with World(spec) as w:
        ps = PlaceStreams(w)
        home = w.object_matrix("box1").copy()
        w.box_poses["box1"] = (0.3, -0.45, home[2, 3], 0.0)     # set aside, picked up again
        w.sync()
        w.attach("box1", ps.grasp("box1", "-y"))
        assert ps.placing("box1")
        np.testing.assert_allclose(ps.object_matrix("box1", "p-box1"), home, atol=1e-9)
        assert ps.initial_placement("box1") == Placement("box1", "table1", -0.216, -0.496,
                                                         home[2, 3], -1.571)


def test_a_blocker_moved_away_and_put_back_solves_and_validates():
    r = solve(_spec(), policy="learned", seed=0, time_limit=30)
    assert r.solved and r.validated, (r.failure, r.problems)
    acts = [(a["name"], a["args"][0]) for a in r.plan if a["name"] in ("pick", "place")]
    assert acts == [("pick", "box1"), ("place", "box1"), ("pick", "box0"), ("place", "box0"),
                    ("pick", "box1"), ("place", "box1")]
    assert r.plan[-1]["args"][1] == "p-box1"
    assert not any("stale-motion" in v for v in r.failure.values())


def test_blocked_sides_are_blamed_when_the_last_side_tried_is_one_the_shape_rules_out():
    """Every side of box0 fails: the front on the hand probe hitting box1 (one level below
    the side decision), the top at the decision itself (the shape rules it out). Tried in
    that order (the random policy's), box1 was never blamed: the front's failure, one level
    deeper than the top's, counted as a side that got past the failing step, so the tier
    that sets box1 aside never opened and the solve ended "exhausted"."""
    probe, dec = _probe_tree()
    br = dec.branch
    side = br.skeleton.operators[0]
    standing = frozenset({("atpose", "box1", "p-box1"), ("atpose", "box0", "p-box0")})
    book = BlameBook()
    front = Node(10, "transition", parent=dec, branch=br, level=1, decision=0)
    dec.children.append(front)
    term = Node(11, "terminal", parent=front, branch=br, level=1)
    front.children.append(term)
    book.failed(probe, front, term, Failure("probe", "grasp-infeasible", culprits=("box1", "p-box1")),
                standing, None)
    assert not book.blame.obstructions                  # one side of two tried
    top = Node(20, "terminal", parent=dec, branch=br, level=0, decision=1)
    dec.children.append(top)
    book.failed(side, dec, top, Failure("side", "grasp-infeasible"), standing, None)
    assert [ob.fact for ob in book.blame.obstructions] == [("atpose", "box1", "p-box1")]
