"""Rearrangement pictures: regions drawn (visual only, never in a planning World), a box
carried with the hand after an attach and left where it was set down after a detach."""
from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from treetamp.viz.camera import Camera, render
from treetamp.viz.frames import REGION_COLOUR, render_replay, replay_world
from treetamp.viz.replay import auto_seconds, build_timeline, show_pose
from treetamp.world.scenario import load_scenario
from treetamp.world.sim import World
from treetamp.world.types import ArmTraj, BaseConf, BaseTraj, Direction, Grasp

# place-0-000 of `treetamp generate place --seed 0`, written out so the test does not
# depend on the generator.
PLACE = """\
name: viz-place
family: place
robot: {base: [0.337, 1.213, 0.159]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.35, 0.71, 0.61]}
  - {name: table2, center: [0.298, -2.451], size: [0.86, 0.85, 0.72]}
obstacles: []
boxes:
  - {name: box0, on: table1, pose: [0.592, 0.194, -1.571], size: [0.055, 0.058, 0.143]}
  - {name: box1, on: table1, pose: [-0.574, 0.135, -2.038], size: [0.06, 0.04, 0.166]}
regions:
  - {name: tray1, on: table2, center: [0.238, -2.654], size: [0.298, 0.3]}
goal: (On box0 tray1)
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "viz-place.yaml"
    path.write_text(PLACE)
    return load_scenario(str(path))


def _position(world, name):
    return np.array(p.getBasePositionAndOrientation(world.bodies[name], physicsClientId=world.cid)[0])


def _green(img: np.ndarray) -> np.ndarray:
    rgb = np.array(REGION_COLOUR[:3]) * 255
    return np.all(np.abs(img.astype(int) - rgb) < 40, axis=2)


def test_regions_are_drawn_visual_only_and_only_when_looked_at(spec):
    plain = World(spec)
    try:
        n_plain = p.getNumBodies(physicsClientId=plain.cid)
    finally:
        plain.close()
    world = replay_world(spec)
    try:
        extra = p.getNumBodies(physicsClientId=world.cid) - n_plain
        assert extra == 5 * len(spec.regions)                # a sheet and four rim strips each
        new = [p.getBodyUniqueId(i, physicsClientId=world.cid)
               for i in range(p.getNumBodies(physicsClientId=world.cid))][-extra:]
        assert not set(new) & set(world.bodies.values())     # the World's logic never sees them
        for b in new:
            assert p.getCollisionShapeData(b, -1, physicsClientId=world.cid) == ()
        g = spec.regions[0]
        top = spec.support_top(g.on)
        # A ray down onto the region hits the table top, not the sheet.
        hit = p.rayTest((g.center[0], g.center[1], top + 0.5), (g.center[0], g.center[1], top - 0.1),
                        physicsClientId=world.cid)[0]
        assert hit[0] == world.bodies[g.on] and hit[3][2] == pytest.approx(top, abs=1e-4)
        # From straight above, the region is a green patch of about its own size.
        cam = Camera((g.center[0], g.center[1], top), 1.0, 0.0, -89.9, 160, 160)
        img = render(world, cam)
        green = _green(img)
        assert green[80, 80]
        frac = green.mean()
        half = np.tan(np.radians(cam.fov / 2)) * cam.distance
        expect = (g.size[0] * g.size[1]) / (2 * half) ** 2
        assert 0.5 * expect < frac < 1.2 * expect
    finally:
        world.close()


def _hand_made(world: World, spec):
    """Drive, reach, grasp box0, carry it (arm moves), set it down, move the arm away."""
    start = spec.robot_base
    base = BaseTraj((BaseConf(*start), BaseConf(start[0] + 0.2, start[1], start[2])), 0.2)
    a0 = tuple(world.arm)
    a1 = tuple(v + d for v, d in zip(a0, (0.3, 0.2, 0.0, 0.1, 0.0, 0.0, 0.0)))
    a2 = tuple(v + d for v, d in zip(a1, (0.4, -0.2, 0.0, 0.2, 0.0, 0.0, 0.0)))
    a3 = tuple(v + d for v, d in zip(a2, (-0.5, 0.0, 0.0, -0.3, 0.0, 0.0, 0.0)))
    grasp = Grasp("box0", Direction.PZ, ((0.0, 0.0, 0.04), (1.0, 0.0, 0.0, 0.0)), 0.1, 0.055)
    return [base, ArmTraj((a0, a1), 0.4), ("attach", "box0", grasp), ArmTraj((a1, a2), 0.5),
            ("detach", "box0"), ArmTraj((a2, a3), 0.6)]


def test_a_box_moves_with_the_hand_while_held_and_stays_after_the_detach(spec):
    world = replay_world(spec)
    try:
        segs = _hand_made(world, spec)
        assert auto_seconds(segs) == 10.0                    # a grasp and a release
        tl = build_timeline(world, segs, fps=10)
        seen = []                                   # (held?, box position, hand pose) per frame
        for q in tl.poses:
            show_pose(world, q)
            seen.append((world.held is not None, _position(world, "box0"), world.tcp_pose_sim()))
        held = [i for i, s in enumerate(seen) if s[0]]
        assert len(held) >= 3 and held == list(range(held[0], held[-1] + 1))
        rel = [np.linalg.inv(seen[i][2]) @ np.r_[seen[i][1], 1.0] for i in held]
        assert np.ptp(np.array(rel)[:, :3], axis=0).max() < 2e-3     # fixed in the hand
        assert np.linalg.norm(seen[held[-1]][1] - seen[held[0]][1]) > 0.05  # and carried
        # Before the grasp the box stands still; after the release it stays where it was set
        # down while the arm goes away.
        assert all(np.allclose(seen[i][1], seen[0][1]) for i in range(held[0]))
        set_down = seen[held[-1] + 1][1]
        assert all(np.allclose(s[1], set_down, atol=1e-9) for s in seen[held[-1] + 1:])
        assert np.linalg.norm(seen[-1][2][:3, 3] - set_down) > 0.05
        # The plan goes on after the grasp, so no display retreat: every held frame lies on
        # the plan's own carry motion a1 -> a2.
        a1, a2 = (np.array(c) for c in segs[3].path)
        for i in held:
            t = np.dot(np.array(tl.poses[i].arm) - a1, a2 - a1) / np.dot(a2 - a1, a2 - a1)
            assert -1e-9 <= t <= 1 + 1e-9
            assert np.allclose(a1 + t * (a2 - a1), tl.poses[i].arm, atol=1e-9)
    finally:
        world.close()


def test_place_replay_of_a_real_solve_ends_with_the_box_in_the_region(spec):
    from treetamp.planner import solve

    r = solve(spec, seed=0, time_limit=60)
    assert r.solved and r.validated, r.problems
    kinds = [s[0] if isinstance(s, tuple) else type(s).__name__ for s in r.segments]
    assert "attach" in kinds and kinds[-1] == "detach"
    world = replay_world(spec)
    try:
        tl = build_timeline(world, r.segments, fps=6)
        show_pose(world, tl.poses[-1])
        g = spec.regions[0]
        x, y, _ = _position(world, "box0")
        assert abs(x - g.center[0]) <= g.size[0] / 2 and abs(y - g.center[1]) <= g.size[1] / 2
        assert world.held is None
        # The last pose is the display retreat: the open hand backed off the placed box.
        assert np.linalg.norm(world.tcp_pose_sim()[:3, 3] - (x, y, _position(world, "box0")[2])) > 0.03
    finally:
        world.close()
    rep = render_replay(spec, r.segments, width=160, height=120, fps=4)
    assert 8 <= len(rep.frames) <= 60
    assert _green(rep.frames[0]).sum() >= 10                 # the tray shows in the picture
