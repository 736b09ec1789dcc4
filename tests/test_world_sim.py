"""The World: loading, state tokens, attachment, collision tests, IK accuracy."""
from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from tests.test_world_fixtures import open_scene
from treetamp.world import robot as R
from treetamp.world.kinematics import rotation_error
from treetamp.world.scenario import load_scenario
from treetamp.world.sim import World, pose_matrix
from treetamp.world.types import BaseConf, Direction, Grasp


@pytest.fixture(scope="module")
def world():
    w = World(load_scenario("open-demo"))
    yield w
    w.close()


def test_robot_is_assembled_from_pybullet_data():
    text = open(R.robot_urdf_path()).read()
    assert "pybullet_data" in text and "base_footprint" in text
    assert "/work/main/src" not in R.robot_urdf_path()


def test_several_worlds_coexist():
    a, b = World(open_scene()), World(open_scene())
    try:
        assert a.cid != b.cid
        a.apply_base((-1.0, 0.5, 0.3))
        pos_b, _ = p.getBasePositionAndOrientation(b.robot, physicsClientId=b.cid)
        assert pos_b[:2] == pytest.approx((-1.5, 0.0))
    finally:
        a.close()
        b.close()


def test_save_restore_round_trip(world):
    tok = world.save()
    world.apply_base(BaseConf(-1.0, 0.7, 1.0))
    world.apply_arm(R.READY)
    g = Grasp("box1", Direction.PZ, ((0.0, 0.0, 0.04), (1.0, 0.0, 0.0, 0.0)), 0.1, 0.05)
    world.attach("box1", g)
    moved = world.save()
    world.restore(tok)
    assert world.base == (-1.4, 0.0, 0.0) and world.arm == R.TUCKED and world.held is None
    pos, _ = p.getBasePositionAndOrientation(world.bodies["box1"], physicsClientId=world.cid)
    assert pos[:2] == pytest.approx((-0.4, 0.1))
    world.restore(moved)
    assert world.held[0] == "box1"
    # the held box follows the hand
    hand = world.tcp_pose_sim() @ np.linalg.inv(pose_matrix(*g.pose))
    pos, _ = p.getBasePositionAndOrientation(world.bodies["box1"], physicsClientId=world.cid)
    assert np.allclose(pos, hand[:3, 3], atol=1e-6)
    world.restore(tok)


def test_base_inside_table_is_a_collision(world):
    hit = world.collision.base_check((0.0, 0.0, 0.0))
    assert hit is not None and hit.startswith("table1")
    assert world.collision.base_check((-1.4, 0.0, 0.0)) is None
    # touching distance: footprint front edge 1 mm from the table edge (margin 3 mm)
    assert world.collision.base_check((-0.6 - 0.25 - 0.001, 0.0, 0.0)) is not None
    assert world.collision.base_check((-0.6 - 0.25 - 0.02, 0.0, 0.0)) is None


def test_tucked_arm_stays_in_the_footprint(world):
    world.set_robot((-3.0, 0.0, 0.0), R.TUCKED)
    for link in range(12):
        lo, hi = p.getAABB(world.robot, link, physicsClientId=world.cid)
        assert -3.0 - 0.25 <= lo[0] and hi[0] <= -3.0 + 0.25
        assert -0.25 <= lo[1] and hi[1] <= 0.25
    assert world.collision.check((-3.0, 0.0, 0.0), R.TUCKED) is None
    world.sync()


def test_self_collision_is_detected(world):
    folded = (0.0, 1.5, 0.0, -2.5, 0.0, 0.0, 0.0)    # forearm folded down onto the base
    hit = world.collision.check((-3.0, 0.0, 0.0), folded)
    assert hit == "self (base_footprint, panda_link5)"
    assert world.collision.check((-3.0, 0.0, 0.0), folded, self_check=False) is None
    world.sync()


def test_counters_count(world):
    before = world.counters.collision_checks
    world.collision.base_check((-1.4, 0.0, 0.0))
    assert world.counters.collision_checks == before + 1


def test_numpy_chain_matches_pybullet(world):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(world.model.lower, world.model.upper)
        world.set_robot((0.3, -0.2, 0.7), q)
        sim = world.tcp_pose_sim()
        mine = world.tcp_matrix((0.3, -0.2, 0.7), q)
        assert np.allclose(sim, mine, atol=1e-6)
    world.sync()


def test_batched_chain_and_descents_match_the_one_by_one_ones(world):
    """fk_jacobian_many is fk_jacobian row by row; solve_many gives what solve_once gives from
    each start: the same successes and failures after the same iterations, the same joints up
    to rounding (reachable targets and ones moved out of reach); restarts() draws what
    seeds() draws one by one."""
    ik, chain = world.ik, world.chain
    rng = np.random.default_rng(8)
    qs = rng.uniform(world.model.lower, world.model.upper, size=(6, 7))
    rot, pos, jac = chain.fk_jacobian_many(qs)
    for k, q in enumerate(qs):
        tip, j1 = chain.fk_jacobian(q)
        assert np.allclose(rot[k], tip[:3, :3], atol=1e-12) and np.allclose(pos[k], tip[:3, 3], atol=1e-12)
        assert np.allclose(jac[k], j1, atol=1e-12)
    outcomes = set()
    for trial in range(24):
        target, _, _ = chain.fk(rng.uniform(world.model.lower, world.model.upper))
        if trial % 3 == 0:
            target[:3, 3] += rng.normal(0.0, 0.3, 3)
        starts = ik.restarts(rng, 8)
        for one, many in zip((ik.solve_once(target, s) for s in starts), ik.solve_many(target, starts)):
            assert (one is None) == (many is None)
            outcomes.add(one is None)
            if one is not None:
                assert one.iterations == many.iterations
                assert np.allclose(one.q, many.q, atol=1e-9)
    assert outcomes == {True, False}                        # both kinds were compared
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    one_by_one = list(ik.seeds(a, restarts=5))
    assert np.array_equal(np.array(one_by_one), ik.restarts(b, 5))


def test_ik_reliable_on_reachable_poses(world):
    """99 % of poses reached by random joint values are solved to < 5 mm and < 2 deg."""
    rng = np.random.default_rng(11)
    solved, n = 0, 100
    for _ in range(n):
        q = rng.uniform(world.model.lower, world.model.upper)
        target, _, _ = world.chain.fk(q)
        res = world.ik.solve(target, rng, first=[R.READY], restarts=40)
        if res is None:
            continue
        world.set_robot((0.0, 0.0, 0.0), res.q)
        sim = world.tcp_pose_sim()
        assert np.linalg.norm(sim[:3, 3] - target[:3, 3]) < 0.005
        assert np.linalg.norm(rotation_error(target[:3, :3], sim[:3, :3])) < math.radians(2)
        assert all(lo <= v <= hi for v, lo, hi in zip(res.q, world.model.lower, world.model.upper))
        solved += 1
    world.sync()
    assert solved >= 98


def test_self_motion_reaches_the_same_pose_with_the_elbow_elsewhere(world):
    """ik.self_motion: every solution it gives puts the tool point where the first one does
    (to the solver's tolerance) with other joint values, the elbow moved round its circle."""
    rng = np.random.default_rng(5)
    moved = 0
    for _ in range(20):
        q = rng.uniform(world.model.lower, world.model.upper)
        target, _, _ = world.chain.fk(q)
        first = world.ik.solve(target, rng, first=[R.READY], restarts=40)
        if first is None:
            continue
        for res in world.ik.self_motion(target, first.q):
            tip, _, _ = world.chain.fk(np.array(res.q))
            assert np.linalg.norm(tip[:3, 3] - target[:3, 3]) < 1e-3
            assert np.linalg.norm(rotation_error(target[:3, :3], tip[:3, :3])) < math.radians(0.5)
            elbow = world.chain.fk(np.array(res.q))[2][3]       # the 4th joint's position
            if np.linalg.norm(np.array(elbow) - np.array(world.chain.fk(np.array(first.q))[2][3])) > 0.02:
                moved += 1
    assert moved >= 10
