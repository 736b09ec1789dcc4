"""Exact planar base motion (world/planar.py, world/floor.py) and the plan-free-motion stream."""
from __future__ import annotations

import math

import numpy as np
import pytest

import treetamp.world  # noqa: F401
from treetamp.streams.pick import Failed, PickStreams
from treetamp.world import floor as F
from treetamp.world import planar as P
from treetamp.world.generate import generate_scenes
from treetamp.world.motion import BASE_RES, base_diff, interpolate
from treetamp.world.sim import World
from treetamp.world.types import BaseConf
from treetamp.world.validate import validate_plan

HALF = 0.25
FOOT = P.Footprint(0.0, 0.0, HALF, HALF)
TABLE = P.Rect("table1", 0.0, 0.0, 0.0, 0.5, 0.3)


def _xy_length(path: P.PlanarPath) -> float:
    w = np.array(path.waypoints)[:, :2]
    return float(np.hypot(*np.diff(w, axis=0).T).sum())


def _hull(points: np.ndarray) -> np.ndarray:
    """Reference convex hull (gift wrapping, counter-clockwise, no collinear points)."""
    pts = np.unique(np.round(points, 12), axis=0)
    start = int(np.lexsort((pts[:, 0], pts[:, 1]))[0])
    out, cur = [], start
    while True:
        out.append(pts[cur])
        cand = (cur + 1) % len(pts)
        for k in range(len(pts)):
            d1, d2 = pts[cand] - pts[cur], pts[k] - pts[cur]
            cr = d1[0] * d2[1] - d1[1] * d2[0]
            if cr < -1e-12 or (abs(cr) <= 1e-12 and np.hypot(*d2) > np.hypot(*d1)):
                cand = k
        cur = cand
        if cur == start:
            return np.array(out)


def test_minkowski_sum_matches_the_hull_of_all_sums():
    sq = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    s = P.minkowski(sq, 0.5 * sq)
    assert np.allclose(sorted(map(tuple, s)), sorted(map(tuple, 1.5 * sq)))
    assert len(P.minkowski(sq, P._box_corners(0, 0, math.pi / 4, 0.5, 0.5))) == 8
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = P._box_corners(*rng.uniform(-1, 1, 2), rng.uniform(-4, 4), *rng.uniform(0.05, 1, 2))
        b = P.disc_polygon(rng.uniform(0.1, 0.5)) if rng.uniform() < 0.3 else \
            -P._box_corners(*rng.uniform(-0.2, 0.2, 2), rng.uniform(-4, 4), *rng.uniform(0.05, 1, 2))
        got, want = P.minkowski(a, b), _hull((a[:, None] + b[None]).reshape(-1, 2))
        assert len(got) == len(want)
        assert np.allclose(np.roll(got, -int(np.argmin(np.hypot(*(got - want[0]).T))), axis=0), want, atol=1e-9)


def test_round_one_table_has_the_known_shortest_length():
    # Same yaw at both ends, start and goal on the y axis behind the table's long sides:
    # the C-obstacle is the table grown by the half footprint, 1.5 x 1.1, and the shortest
    # path goes round its nearer short end through two corners.
    a, b = (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)
    path = P.plan(a, b, (TABLE,), FOOT)
    assert isinstance(path, P.PlanarPath)
    c = (0.75, 0.55)
    want = 2 * math.hypot(c[0], 1.0 - c[1]) + 2 * c[1]
    assert path.length == pytest.approx(want, abs=1e-9)
    assert _xy_length(path) == pytest.approx(want, abs=1e-9)
    assert all(q[2] == 0.0 for q in path.waypoints)
    # Every point the replay checks is free of the table (touching the grown outline is allowed).
    pts = [np.array(path.waypoints[0])]
    for u, v in zip(path.waypoints, path.waypoints[1:]):
        pts += interpolate(np.array(u), np.array(v), base_diff, BASE_RES)
    assert (P.footprint_hits(np.array(pts), (TABLE,), P.Footprint(0, 0, HALF - 1e-6, HALF - 1e-6)) < 0).all()


def test_a_turn_happens_only_where_the_disc_is_free():
    a, b = (0.0, -1.0, 0.0), (0.0, 1.0, math.pi / 2)
    path = P.plan(a, b, (TABLE,), FOOT)
    assert isinstance(path, P.PlanarPath)
    assert path.waypoints[-1][2] == pytest.approx(math.pi / 2)
    pts = [np.array(path.waypoints[0])]
    for u, v in zip(path.waypoints, path.waypoints[1:]):
        pts += interpolate(np.array(u), np.array(v), base_diff, BASE_RES)
    pts = np.array(pts)
    turning = np.abs(((pts[:, 2] + math.pi) % (2 * math.pi)) - math.pi) > 1e-9
    turning &= np.abs(pts[:, 2] - math.pi / 2) > 1e-9
    disc = P.Layer.of((TABLE,), P.disc_polygon(FOOT.radius))
    assert turning.any()
    assert not disc.inside(pts[turning, :2]).any()
    assert (P.footprint_hits(pts, (TABLE,), P.Footprint(0, 0, HALF - 1e-6, HALF - 1e-6)) < 0).all()


def test_goal_inside_an_obstacle_is_refused_naming_it():
    pillar = P.Rect("pillar3", 2.0, 0.0, 0.4, 0.15, 0.2)
    out = P.plan((0.0, -1.0, 0.0), (2.1, 0.1, 0.0), (TABLE, pillar), FOOT)
    assert isinstance(out, P.PlanarFailure)
    assert (out.reason, out.body) == ("goal-blocked", "pillar3")
    out = P.plan((0.3, 0.0, 1.0), (2.0, 2.0, 0.0), (TABLE, pillar), FOOT)
    assert (out.reason, out.body) == ("start-blocked", "table1")


def test_a_gap_narrower_than_the_footprint_is_not_passed():
    # Two walls leave a 0.49 m slot across the straight way: the path must go round them.
    walls = (P.Rect("w1", 0.0, 1.245, 0.0, 0.1, 1.0), P.Rect("w2", 0.0, -1.245, 0.0, 0.1, 1.0))
    a, b = (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    path = P.plan(a, b, walls, FOOT)
    assert isinstance(path, P.PlanarPath)
    assert path.length > 4.0                                  # round a wall's end, not through
    # Closed round the start: no path at all.
    box = (P.Rect("n", 0, 1, 0, 1.2, 0.1), P.Rect("s", 0, -1, 0, 1.2, 0.1),
           P.Rect("e", 1, 0, 0, 0.1, 1.2), P.Rect("w", -1, 0, 0, 0.1, 1.2))
    out = P.plan((0.0, 0.0, 0.0), (3.0, 0.0, 1.0), box, FOOT)
    assert isinstance(out, P.PlanarFailure) and out.reason == "no-path"
    # A 0.51 m slot is passed straight.
    wide = (P.Rect("w1", 0.0, 1.255, 0.0, 0.1, 1.0), P.Rect("w2", 0.0, -1.255, 0.0, 0.1, 1.0))
    path = P.plan(a, b, wide, FOOT)
    assert path.length == pytest.approx(2.0)


def test_footprint_hits_matches_a_point_sample():
    rng = np.random.default_rng(0)
    rects = (TABLE, P.Rect("p", 1.2, 0.5, 0.7, 0.2, 0.1))
    poses = np.column_stack([rng.uniform(-2, 2, 400), rng.uniform(-2, 2, 400), rng.uniform(-3, 3, 400)])
    hits = P.footprint_hits(poses, rects, FOOT)
    # A fine grid of points in each footprint, tested against each rectangle directly.
    g = np.linspace(-HALF * 0.999, HALF * 0.999, 25)
    gx, gy = (v.ravel()[None, :] for v in np.meshgrid(g, g))
    c, s_ = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    px, py = poses[:, :1] + c * gx - s_ * gy, poses[:, 1:2] + s_ * gx + c * gy      # (N, G)
    sampled = np.zeros(len(poses), dtype=bool)
    for r in rects:
        cr, sr = math.cos(r.yaw), math.sin(r.yaw)
        lx, ly = (px - r.x) * cr + (py - r.y) * sr, -(px - r.x) * sr + (py - r.y) * cr
        sampled |= ((np.abs(lx) <= r.hx) & (np.abs(ly) <= r.hy)).any(axis=1)
    assert (hits[sampled] >= 0).all()
    # No sample inside: either free, or an overlap thinner than the grid spacing.
    for q, h in zip(poses[~sampled], hits[~sampled]):
        assert h < 0 or _overlap_is_thin(q, rects[h])
    assert sampled.sum() > 50 and (~sampled).sum() > 50


def _overlap_is_thin(q, r: P.Rect) -> bool:
    shrunk = P.Footprint(0.0, 0.0, HALF - 0.03, HALF - 0.03)
    return P.footprint_hits(np.array([q]), (r,), shrunk)[0] < 0


def test_stream_paths_replay_free_on_generated_scenes():
    rng = np.random.default_rng(3)
    checked = []
    for family in ("open", "cluttered"):
        for spec in generate_scenes(family, 2, 11):
            w = World(spec)
            s = PickStreams(w)
            t = spec.tables[0]
            hx = t.size[0] / 2
            ends = [BaseConf(t.center[0] - hx - 0.35, t.center[1], float(rng.uniform(-3, 3))),
                    BaseConf(t.center[0] + hx + 0.35, t.center[1] + 0.1, float(rng.uniform(-3, 3)))]
            if any(w.collision.base_check(q.as_tuple()) for q in ends):
                w.close()
                continue
            a = s.plan_free_motion(BaseConf(*w.base), ends[0], np.random.default_rng(1))
            b = s.plan_free_motion(ends[0], ends[1], np.random.default_rng(1))
            again = s.plan_free_motion(ends[0], ends[1], np.random.default_rng(1))
            w.close()
            assert not isinstance(a, Failed) and not isinstance(b, Failed), (a, b)
            assert b == again                                  # same seed, same path
            # Replay both drives in a fresh scene (validate_plan wants a grasp at the end:
            # only the motion problems are of interest here).
            report = validate_plan(spec, [a, b])
            motion = [m for m in report.problems if "hits" in m or "starts at" in m]
            assert not motion, motion
            checked.append(family)
    # A scene whose drawn end is blocked is skipped, but each family must have been driven
    # (these seeds: one scene of each).
    assert sorted(set(checked)) == ["cluttered", "open"], checked


def test_stream_refuses_a_goal_in_a_table():
    spec = generate_scenes("open", 1, 5)[0]
    w = World(spec)
    s = PickStreams(w)
    t = spec.tables[0]
    out = s.plan_free_motion(BaseConf(*w.base), BaseConf(t.center[0], t.center[1], 0.0), np.random.default_rng(0))
    w.close()
    assert isinstance(out, Failed) and out.reason == "base-collision" and t.name in out.detail


def test_floor_rects_and_footprint_of_the_tucked_robot():
    spec = generate_scenes("cluttered", 1, 2)[0]
    w = World(spec)
    rects = F.floor_rects(w)
    names = {r.name for r in rects}
    assert {t.name for t in spec.tables} <= names
    assert {o.name for o in spec.obstacles if o.on == "floor"} <= names
    # Boxes on the table lie inside it: the planner drops them, the free space is the same.
    kept = {r.name for r in P.uncovered(rects)}
    assert kept == {t.name for t in spec.tables} | {o.name for o in spec.obstacles if o.on == "floor"}
    foot = F.robot_footprint(w, w.arm)
    assert (foot.cx, foot.cy) == (0.0, 0.0) and foot.hx == pytest.approx(0.25 + 0.004)
    w.close()


def test_an_untucked_arm_gets_a_bounding_outline_and_a_checked_path():
    from treetamp.world import robot as R
    spec = generate_scenes("open", 1, 4)[0]
    w = World(spec)
    try:
        w.apply_arm(R.READY)                       # hand in front of the base, outside the square
        foot = F.robot_footprint(w, w.arm)
        assert foot.cx + foot.hx > 0.3 and foot.hx >= 0.25 and foot.hy >= 0.25
        s = PickStreams(w)
        t = spec.tables[0]
        hx = t.size[0] / 2
        a = BaseConf(t.center[0] - hx - 0.9, t.center[1], 0.0)
        b = BaseConf(t.center[0] + hx + 0.9, t.center[1], math.pi)
        out = s.plan_free_motion(a, b, np.random.default_rng(0))
        assert not isinstance(out, Failed), out
        pts = [np.array(c.as_tuple()) for c in out.waypoints]
        for u, v in zip(pts, pts[1:]):
            for q in interpolate(u, v, base_diff, BASE_RES):
                assert w.collision.check(tuple(q), R.READY, self_check=False) is None
    finally:
        w.close()


def test_arm_motion_from_the_tucked_arm_is_free_and_repeatable():
    from treetamp.streams.pick import DIRECTIONS
    from treetamp.world import robot as R
    from treetamp.world.motion import ARM_RES, plain_diff
    spec = generate_scenes("open", 1, 9)[0]
    w = World(spec)
    try:
        s, rng = PickStreams(w), np.random.default_rng(4)
        done = 0
        for d in DIRECTIONS:
            g = s.grasp(spec.target, d)
            if isinstance(g, Failed):
                continue
            for _ in range(12):
                q = s.base_position(spec.target, g, rng.uniform(0, 1, 3))
                conf = None if isinstance(q, Failed) else s.inverse_kinematics(spec.target, g, q, rng)
                if conf is None or isinstance(conf, Failed):
                    continue
                tr = s.plan_arm_motion(q, conf, np.random.default_rng(1))
                assert tr == s.plan_arm_motion(q, conf, np.random.default_rng(1))
                assert not isinstance(tr, Failed) and tr.path[0] == R.TUCKED
                pts = [np.array(c) for c in tr.path[:-1]]       # the approach may touch the target
                for u, v in zip(pts, pts[1:]):
                    for c in interpolate(u, v, plain_diff, ARM_RES):
                        assert w.collision.check(q.as_tuple(), tuple(c), fingers=R.FINGER_OPEN) is None
                done += 1
                break
        assert done >= 2
    finally:
        w.close()


def test_an_end_within_the_pad_of_a_table_is_still_planned_in_the_plane():
    spec = generate_scenes("open", 1, 6)[0]
    w = World(spec)
    try:
        t = spec.tables[0]
        hx = t.size[0] / 2
        a = np.array([t.center[0] - hx - 0.25 - 0.0035, t.center[1], 0.0])   # 3.5 mm: inside the pad
        b = np.array([t.center[0] + hx + 0.6, t.center[1], 1.0])
        assert w.collision.base_check(tuple(a)) is None
        free = lambda c: w.collision.check(tuple(c), w.arm, self_check=False) is None   # noqa: E731
        path = F.plan_base_path(w, a, b, w.arm, free, base_diff, BASE_RES)
        assert path is not None and len(path) > 2
    finally:
        w.close()


def test_the_simulator_checks_only_what_the_plane_cannot_vouch_for():
    spec = generate_scenes("open", 1, 6)[0]
    w = World(spec)
    try:
        t = spec.tables[0]
        hx = t.size[0] / 2
        calls = []
        sim = lambda c: calls.append(1) or w.collision.check(tuple(c), w.arm, self_check=False) is None  # noqa: E731
        a = np.array([t.center[0] - hx - 0.6, t.center[1], 0.0])
        b = np.array([t.center[0] + hx + 0.6, t.center[1], 1.0])
        path = F.plan_base_path(w, a, b, w.arm, sim, base_diff, BASE_RES)
        assert path is not None and len(path) > 2 and not calls     # round the table, in the plane
        for u, v in zip(path, path[1:]):                              # and PyBullet agrees
            for q in interpolate(u, v, base_diff, BASE_RES):
                assert w.collision.check(tuple(q), w.arm, self_check=False) is None
        near = np.array([t.center[0] - hx - 0.25 - 0.0035, t.center[1], 0.0])   # inside the pad
        assert F.plan_base_path(w, near, b, w.arm, sim, base_diff, BASE_RES) is not None and calls
    finally:
        w.close()
