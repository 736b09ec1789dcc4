"""The learned policy's view of stacks (issue 22, item 5): a box set on a box is drawn on it,
a stack placement is a scene the policy can look at, and a box with another on it is not
pickable, in the labels as in the planner."""
from __future__ import annotations

import numpy as np
import pytest

from treetamp.world.scenario import load_scenario_text
from treetamp.world.sim import World
from treetamp.world.types import Direction, Grasp, Placement

from tests.test_stacks import SCENE as _STACK1

# box1 stands on box0 (its bottom at 0.7 + 0.08 = 0.78); box2 stands apart on the table.
SCENE = _STACK1.replace("name: stack1", "name: stackview")
TOP_OF_BOX1 = 0.7 + 0.08 + 0.06


def _spec():
    return load_scenario_text(SCENE, "s.yaml")


def _hold(world, name):
    world.held = (name, Grasp(name, Direction.PZ, ((0, 0, 0), (0, 0, 0, 1)), 0.1, 0.05))


def test_a_box_set_on_a_stack_stands_on_it_in_the_scene_now():
    from treetamp.heuristics.scene_now import scene_now

    spec = _spec()
    world = World(spec)
    try:
        assert scene_now(world) is spec
        world.box_poses["box2"] = (-0.4, 0.1, TOP_OF_BOX1 + 0.05, 0.3)     # on box1's top
        now = scene_now(world)
        assert now.box("box2").on == "box1"
        assert now.bottom(now.box("box2")) == pytest.approx(TOP_OF_BOX1)
        assert now.box("box1") == spec.box("box1")                        # untouched: as stated
        # moved on the table: the table (its height, not a box's)
        world.box_poses["box2"] = (0.3, -0.2, 0.75, 0.0)
        assert scene_now(world).box("box2").on == "table1"
    finally:
        world.close()


def test_a_stack_placement_is_a_scene_the_policy_can_look_at():
    from treetamp.heuristics.scene_now import scene_now

    spec = _spec()
    world = World(spec)
    try:
        _hold(world, "box2")
        # sample-stack-pose names the box below as the Placement's surface (not a table or region)
        there = scene_now(world, Placement("box2", "box1", -0.4, 0.1, TOP_OF_BOX1 + 0.05, 0.3))
        assert there.box("box2").on == "box1"
        assert there.bottom(there.box("box2")) == pytest.approx(TOP_OF_BOX1)
        tray = scene_now(world, Placement("box2", "table1", 0.3, -0.2, 0.75, 0.0))
        assert tray.box("box2").on == "table1"
    finally:
        world.held = None
        world.close()


def test_the_height_maps_show_a_box_on_a_stack_at_its_real_height():
    from treetamp.heuristics import features as F
    from treetamp.heuristics.scene_now import scene_now

    spec = _spec()
    world = World(spec)
    renderer = F.SceneRenderer()
    try:
        world.box_poses["box2"] = (-0.4, 0.1, TOP_OF_BOX1 + 0.05, 0.3)
        now = scene_now(world)
        renderer.reload(now)
        img = renderer.height_maps("box2")
        c = F.RES // 2
        # its own top, 10 cm above its bottom (drawn at table height inside the stack, the
        # stack's top would read 0.14 there); the floor 0.84 m below its bottom
        assert img[0, c, c] == pytest.approx(0.10, abs=0.01)
        assert img[1].min() == pytest.approx(-TOP_OF_BOX1, abs=0.01)
        assert F.target_scalars(now.box("box2").size, now.bottom(now.box("box2")))[3] == pytest.approx(TOP_OF_BOX1)
    finally:
        renderer.close()
        world.close()


def test_a_box_with_one_on_top_is_labelled_not_pickable_as_the_planner_has_it():
    from treetamp.heuristics.evaluate import hand_fits
    from treetamp.heuristics.labels import REASONS, covered_boxes, label_scene

    spec = _spec()
    assert covered_boxes(spec) == {"box0"}
    lab = label_scene(spec, targets=["box0", "box1"], random_bases=2, sweep=(), dense=())
    assert lab.direction[0].tolist() == [0] * 5
    assert lab.reason[0].tolist() == [REASONS.index("covered")] * 5
    assert not hand_fits(lab.reason)[0].any()               # exact zeros, not the network's
    assert not np.isin(0, lab.base_target)                  # no base samples for it
    # the box on top: its support height is box0's top, and it can be grasped from above
    assert lab.scalars[1, 3] == pytest.approx(0.78)
    assert lab.direction[1, 0] == 1


def test_the_policy_gives_a_covered_box_no_direction_and_sees_the_top_box_on_its_stack():
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.place import PlaceStreams

    spec = _spec()
    world = World(spec)
    try:
        pol = LearnedPolicy(world, PlaceStreams(world))
        assert all(v == 0.0 for v in pol.direction_scores("box0").values())
        top = pol.view("box1")
        assert top[1][3] == pytest.approx(0.78)
        assert top[2][0] > 0.5                                # from above: free
    finally:
        world.close()


# ---------------------------------------------------------------- datagen on every family
def test_datagen_makes_stacked_scenes_from_the_stacking_family():
    from treetamp.heuristics.datagen import families, scenes_of
    from treetamp.world.checks import scene_problems
    from treetamp.world.generate import FAMILIES, generate_scenes

    assert set(FAMILIES) < set(families()) and "stacked" in families()
    got = scenes_of("stacked", 3, 7)
    plain = generate_scenes("stacking", 3, 7)
    assert [s.name for s in got] == ["stacked-7-000", "stacked-7-001", "stacked-7-002"]
    assert scenes_of("stacked", 2, 7) == got[:2]                 # prefix-stable, as generate_scenes
    for i, (s, p) in enumerate(zip(got, plain)):
        names = {b.name for b in s.boxes}
        on_boxes = [b for b in s.boxes if b.on in names]
        assert len(on_boxes) == 1 + i % (len(s.boxes) - 1)       # levels built by the index
        assert scene_problems(s, {}) == []                        # a valid scene: nothing floats
        top = max(s.boxes, key=s.bottom)
        assert s.bottom(top) == pytest.approx(s.support_top("table1") + 0.05 * len(on_boxes))
        assert {b.name for b in p.boxes} == names


def test_datagen_takes_every_family_and_all(monkeypatch, tmp_path):
    import treetamp.heuristics.datagen as D
    from treetamp.cli import main

    seen = {}

    def fake(families, scenes, seed, out, **kw):
        seen["families"] = list(families)
        return {"shards": 0, "scenes_labelled_this_run": 0, "elapsed_s": 0.0}

    monkeypatch.setattr(D, "datagen", fake)
    assert main(["datagen", "--families", "all", "--scenes", "1", "--seed", "4000", "--out", str(tmp_path / "d")]) == 0
    assert seen["families"] == list(D.families())
    assert main(["datagen", "--families", "kitchen", "stacked", "kitchen", "--scenes", "1", "--seed", "4000",
                 "--out", str(tmp_path / "d")]) == 0
    assert seen["families"] == ["kitchen", "stacked"]
    assert main(["datagen", "--families", "towers", "--scenes", "1", "--seed", "1", "--out", str(tmp_path / "d")]) == 2


def test_the_policy_view_of_a_stack_is_the_reference_geometry_bit_for_bit():
    from treetamp.heuristics import reach as RC
    from treetamp.heuristics.datagen import scenes_of
    from treetamp.heuristics.oneview import view_geometry

    for spec in scenes_of("stacked", 3, 5)[1:]:                 # towers of 2 and 3 levels
        for b in spec.boxes:
            reach, grid = view_geometry(spec, b.name)
            assert np.array_equal(reach, RC.target_reach_features(spec, b.name)), (spec.name, b.name)
            assert np.array_equal(grid, RC.ring_grid(spec, b.name)), (spec.name, b.name)


def test_the_base_of_a_put_back_is_ranked_on_the_box_standing_where_it_started():
    """sample-base-position for a box in the hand going back to its initial pose p-BOX (an
    (AtPose BOX p-BOX) goal): the pose is a name, not a Placement. Before, the policy looked
    the held box up in the scene now (which leaves it out) and raised KeyError."""
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.place import PlaceStreams

    spec = _spec()
    world = World(spec)
    try:
        streams = PlaceStreams(world)
        g = streams.grasp("box2", Direction.PZ)
        world.held = ("box2", g)
        pol = LearnedPolicy(world, streams)

        class Step:
            stream, inputs = "sample-base-position", ("box2", "p-box2", "+z", "#g0")

        class Decision:
            kind, dim = "continuous", 3

        seed = pol.propose(Step(), Decision(), {"#g0": g}, [], np.random.default_rng(0))
        assert seed.shape == (3,)
        assert any(k[1] == "box2" for k in pol._ranked)            # ranked, not a random draw
    finally:
        world.held = None
        world.close()
