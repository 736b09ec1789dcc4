"""Plan replay: timelines from real plans, a real GIF of a real solve, MP4 where ffmpeg exists."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

from treetamp.errors import InputError
from treetamp.planner import solve
from treetamp.viz import video
from treetamp.viz.frames import replay_world, write_replay
from treetamp.viz.replay import build_timeline, sample_path, show_pose
from treetamp.world.scenario import load_scenario
from treetamp.world.types import ArmTraj, BaseTraj

SCENE = "open-demo"


@pytest.fixture(scope="module")
def solved():
    r = solve(SCENE, seed=0, time_limit=60)
    assert r.solved and r.validated, r.problems
    return r


@pytest.fixture(scope="module")
def gif(solved, tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "solve.gif"
    info = write_replay(load_scenario(SCENE), solved.segments, path)
    return path, info


def test_sample_path_keeps_ends_and_wraps_yaw():
    from treetamp.world.motion import base_diff

    pts = [np.array([0.0, 0.0, 3.0]), np.array([1.0, 0.0, -3.0])]
    out = sample_path(pts, 9, base_diff)
    assert np.allclose(out[0], pts[0]) and np.allclose(out[-1][:2], pts[1][:2])
    # 3.0 -> -3.0 rad is a 0.28 rad turn through pi, not 6 rad back through 0.
    assert all(abs(q[2]) > 2.9 for q in out)
    steps = np.diff([q[0] for q in out])
    assert steps[len(steps) // 2] > steps[0]          # eased: slow start, faster middle


def test_timeline_follows_the_plan(solved):
    spec = load_scenario(SCENE)
    world = replay_world(spec)
    try:
        tl = build_timeline(world, solved.segments, fps=12.5, max_seconds=6.0)
        base = next(s for s in solved.segments if isinstance(s, BaseTraj))
        arm = next(s for s in solved.segments if isinstance(s, ArmTraj))
        first, last = tl.poses[0], tl.poses[-1]
        assert first.base == tuple(spec.robot_base)
        assert np.allclose(last.base, base.waypoints[-1].as_tuple())
        assert 3.0 <= tl.seconds <= 6.0 + 1e-9
        # The fingers close at the grasp and stay closed; the box is held at the end.
        assert first.fingers > last.fingers
        assert world.held is not None and world.held[0] == spec.target
        # The retreat: the last pose backs the hand out to the pre-grasp, carrying the box.
        assert np.allclose(last.arm, arm.path[-2])
        at_grasp = [p for p in tl.poses if np.allclose(p.arm, arm.path[-1])][-1]
        show_pose(world, at_grasp)
        before = world.tcp_pose_sim()[:3, 3].copy()
        box_before = np.array(_box_position(world, spec.target))
        show_pose(world, last)
        moved = world.tcp_pose_sim()[:3, 3] - before
        box_moved = np.array(_box_position(world, spec.target)) - box_before
        assert np.linalg.norm(moved) > 1e-3 and np.allclose(moved, box_moved, atol=2e-3)
    finally:
        world.close()


def _box_position(world, name):
    import pybullet as p

    return p.getBasePositionAndOrientation(world.bodies[name], physicsClientId=world.cid)[0]


def test_timeline_rejects_unknown_segments():
    world = replay_world(load_scenario(SCENE))
    try:
        with pytest.raises(ValueError, match="cannot replay"):
            build_timeline(world, ["teleport"])
    finally:
        world.close()


def test_gif_of_a_real_solve_is_a_small_valid_animation(gif):
    path, info = gif
    im = Image.open(path)
    assert im.format == "GIF" and im.size == (320, 240)
    assert im.n_frames == info.frames and 30 <= im.n_frames <= 90
    frames = [np.asarray(f.convert("RGB"), dtype=np.int16) for f in ImageSequence.Iterator(im)]
    durations = [f.info["duration"] for f in ImageSequence.Iterator(Image.open(path))]
    assert 3.0 <= sum(durations) / 1000 <= 6.5
    assert durations[0] >= 400 and durations[-1] >= 800       # holds at the start and the end
    # The robot moves: consecutive frames differ, and the start and end differ a lot.
    changed = [np.abs(a - b).sum() > 0 for a, b in zip(frames, frames[1:])]
    assert all(changed)
    assert np.mean(np.abs(frames[0] - frames[-1]) > 30) > 0.01
    # The target (red) is on screen in the first frame: the camera frames the table.
    red = (frames[0][:, :, 0] > 180) & (frames[0][:, :, 1] < 110) & (frames[0][:, :, 2] < 110)
    assert red.sum() >= 5
    assert 20_000 < path.stat().st_size == info.bytes < 3_000_000


def test_bad_replay_paths_fail_before_rendering(tmp_path, monkeypatch):
    with pytest.raises(InputError, match=r"\.gif or \.mp4"):
        video.check_path(tmp_path / "x.avi")
    monkeypatch.setattr(video, "find_ffmpeg", lambda: None)
    with pytest.raises(InputError, match="imageio-ffmpeg"):
        write_replay(load_scenario(SCENE), [], tmp_path / "x.mp4")


@pytest.mark.skipif(video.find_ffmpeg() is None, reason="no ffmpeg encoder installed")
def test_mp4_where_ffmpeg_exists(tmp_path):
    import imageio_ffmpeg

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(5)]
    path = tmp_path / "x.mp4"
    size = video.write_animation(frames, [0.2, 0.2, 0.2, 0.2, 1.2], path)
    assert size > 1000 and path.read_bytes()[4:8] == b"ftyp"
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 50 and secs == pytest.approx(2.0, abs=0.1)
