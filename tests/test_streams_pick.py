"""The pick streams on scenes with known geometry, and typed failures."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.test_world_fixtures import centre_scene, open_scene, walled_scene
from treetamp.streams.pick import (DIRECTIONS, ArmConf, ArmTraj, BaseConf, BaseTraj, Direction, Grasp,
                                   PickStreams, Failed)
from treetamp.world import robot as R
from treetamp.world.scenario import load_scenario
from treetamp.world.sim import World
from treetamp.world.validate import validate_plan


def feasible(spec) -> dict[str, bool]:
    w = World(spec)
    try:
        ps = PickStreams(w)
        return {str(d): ps.direction_feasible("box1", d, np.random.default_rng(1), bases=25)[0]
                for d in DIRECTIONS}
    finally:
        w.close()


def test_directions_order():
    assert [str(d) for d in DIRECTIONS] == ["+z", "+x", "-x", "+y", "-y"]


def test_box_in_the_open_has_all_five_directions():
    assert feasible(open_scene()) == {d: True for d in ("+z", "+x", "-x", "+y", "-y")}


def test_walls_on_two_sides_close_exactly_those_two():
    assert feasible(walled_scene()) == {"+z": True, "+x": False, "-x": True, "+y": False, "-y": True}


def test_box_at_the_centre_of_a_big_table_has_none():
    w = World(centre_scene())
    try:
        ps = PickStreams(w)
        rng = np.random.default_rng(0)
        grid = [np.array(s) for s in itertools.product((0.0, 0.25, 0.5, 0.75, 1.0), repeat=3)]
        for d in DIRECTIONS:
            g = ps.grasp("box1", d)
            assert isinstance(g, Grasp)
            for s in grid:
                q = ps.base_position("box1", g, s)
                assert isinstance(q, Failed) and q.reason == "base-collision"
            # The nearest free base (front edge at the table edge) is out of reach too.
            a = ps.inverse_kinematics("box1", g, BaseConf(-1.2 - 0.26, 0.0, 0.0), rng)
            assert isinstance(a, Failed) and a.reason in ("out-of-reach", "ik-unreachable")
    finally:
        w.close()


@pytest.fixture()
def streams():
    w = World(open_scene())
    yield PickStreams(w)
    w.close()


def test_base_position_inside_table_rejected(streams):
    g = streams.grasp("box1", Direction.PZ)
    q = streams.base_position("box1", g, np.array([0.0, 0.5, 0.5]))   # radius 0.3: on the table
    assert isinstance(q, Failed) and q.reason == "base-collision" and "table1" in q.detail


def test_base_position_is_deterministic_and_faces_the_target(streams):
    g = streams.grasp("box1", Direction.NX)
    s = np.array([0.9, 0.5, 0.5])
    q1, q2 = streams.base_position("box1", g, s), streams.base_position("box1", g, s)
    assert isinstance(q1, BaseConf) and q1 == q2
    assert q1.x < -0.3 and abs(q1.y) < 1e-6 and abs(q1.yaw) < 1e-6     # on the -x side, facing +x


def test_grasp_direction_is_cheap_and_typed(streams):
    assert streams.grasp_direction("box1", "+z") is Direction.PZ
    f = streams.grasp_direction("box1", "-z")
    assert isinstance(f, Failed) and f.reason == "grasp-infeasible"
    f = streams.grasp_direction("nobox", "+z")
    assert isinstance(f, Failed)
    assert streams.world.counters.streams["sample-grasp-direction"] == 3


def test_wide_box_cannot_be_grasped():
    from treetamp.world.scenario import Box, SceneSpec, Table
    spec = SceneSpec("wide", "open", (-1.5, 0.0, 0.0), (Table("table1", (0.0, 0.0), (0.5, 0.5, 0.7)),), (),
                     (Box("box1", "table1", (0.0, 0.0, 0.0), (0.12, 0.12, 0.1)),), "(Holding box1)")
    w = World(spec)
    try:
        f = PickStreams(w).grasp_direction("box1", "+z")
        assert isinstance(f, Failed) and "wide" in f.detail
    finally:
        w.close()


def test_ik_solution_is_verified_and_free(streams):
    rng = np.random.default_rng(5)
    g = streams.grasp("box1", Direction.PZ)
    q = BaseConf(-0.75, 0.0, 0.0)
    a = streams.inverse_kinematics("box1", g, q, rng)
    assert isinstance(a, ArmConf) and len(a.joints) == 7 and len(a.pregrasp) == 7
    w = streams.world
    tcp = w.tcp_matrix(q.as_tuple(), a.joints)
    want = streams.grasp_matrix("box1", g)
    assert np.linalg.norm(tcp[:3, 3] - want[:3, 3]) < 0.005
    assert w.collision.check(q.as_tuple(), a.joints, ignore=("box1",)) is None
    assert w.counters.ik_calls == 1


def test_full_pick_validates_and_corruption_is_caught():
    spec = load_scenario("open-demo")
    w = World(spec)
    try:
        ps, rng = PickStreams(w), np.random.default_rng(2)
        plan = None
        for i in range(100):
            d = DIRECTIONS[i % 5]
            g = ps.grasp("box1", d)
            if isinstance(g, Failed):
                continue
            q = ps.base_position("box1", g, rng.uniform(0, 1, 3))
            if isinstance(q, Failed):
                continue
            bt = ps.plan_free_motion(BaseConf(*w.base), q, rng)
            if isinstance(bt, Failed):
                continue
            tok = w.save()
            w.apply_base(q)
            a = ps.inverse_kinematics("box1", g, q, rng)
            at = ps.plan_arm_motion(q, a, rng) if isinstance(a, ArmConf) else a
            if isinstance(at, ArmTraj):
                plan = [bt, at, ("attach", "box1", g)]
                break
            w.restore(tok)
        assert plan is not None
        assert isinstance(plan[0], BaseTraj) and plan[1].path[0] == R.TUCKED
    finally:
        w.close()
    report = validate_plan(spec, plan)
    assert report.ok, report.problems
    # a grasp that the arm does not reach
    wrong = Grasp("box1", g.direction, ((0.0, 0.0, 0.2), g.pose[1]), g.approach, g.width)
    assert not validate_plan(spec, [plan[0], plan[1], ("attach", "box1", wrong)]).ok
    # the base driving through the table
    through = BaseTraj((plan[0].waypoints[0], BaseConf(0.0, 0.0, 0.0)), 1.4)
    rep = validate_plan(spec, [through])
    assert not rep.ok and any("table1" in m for m in rep.problems)
    assert any("holds nothing" in m for m in rep.problems)


def test_free_motion_goes_around_a_table():
    spec = load_scenario("open-demo")
    w = World(spec)
    try:
        ps = PickStreams(w)
        t = ps.plan_free_motion(BaseConf(-1.4, 0.0, 0.0), BaseConf(1.4, 0.0, 0.0), np.random.default_rng(0))
        assert isinstance(t, BaseTraj) and len(t.waypoints) > 2 and t.length > 2.8
        f = ps.plan_free_motion(BaseConf(-1.4, 0.0, 0.0), BaseConf(0.0, 0.0, 0.0), np.random.default_rng(0))
        assert isinstance(f, Failed) and f.reason == "base-collision" and "table1" in f.detail
    finally:
        w.close()
    assert validate_plan(spec, [t]).problems == ["at the end the hand holds nothing, the goal wants box1"]
