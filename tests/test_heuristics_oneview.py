"""The fast first view of a target gives what the reference code gives.

- oneview.view_geometry against reach.target_reach_features + reach.ring_grid (kept as the
  slow reference, and what training uses): bit for bit, every family, every box;
- the SceneRenderer (one multibody, reloaded between scenes) against separate bodies in a
  fresh client, the way it was first built: pixel for pixel, and `sync` hiding a box;
- the im2col gather of nn.conv3x3_relu_pool against the sliding-window version;
- LearnedPolicy's direction probabilities and base rankings against values computed by the
  code before the speed-up (tests/data/heuristics_first_view.json, see its "about").
"""
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

import treetamp.world  # noqa: F401  (pybullet without its banner)
import pybullet as p
from treetamp.heuristics import features as F
from treetamp.heuristics import nn
from treetamp.heuristics import reach as RC
from treetamp.heuristics.oneview import view_geometry
from treetamp.world.generate import generate_scenes

FAMILIES = ("open", "blocked", "cluttered", "unreachable")
FIXTURE = Path(__file__).parent / "data" / "heuristics_first_view.json"


def _scenes(n=3, seed=5):
    return [s for f in FAMILIES for s in generate_scenes(f, n, seed)]


def test_view_geometry_equals_reference_bit_for_bit():
    for spec in _scenes():
        for b in spec.boxes:
            reach, grid = view_geometry(spec, b.name)
            assert np.array_equal(reach, RC.target_reach_features(spec, b.name)), (spec.name, b.name)
            ref = RC.ring_grid(spec, b.name)
            assert np.array_equal(grid, ref), (spec.name, b.name)
            reach_free, grid_free = view_geometry(spec, b.name, full=False)     # the policy's
            free = ref[..., 0] > 0.5
            assert np.array_equal(reach_free, reach) and np.array_equal(grid_free[free], ref[free])
            assert not grid_free[~free].any()
            alone, none = view_geometry(spec, b.name, full=False, with_grid=False)   # a placement's base ranking
            assert none is None and np.array_equal(alone, reach)


def _reference_maps(spec) -> dict[str, np.ndarray]:
    """Height maps from separate bodies with collision shapes in a fresh client (the first
    SceneRenderer), through the renderer's own camera code."""
    r = F.SceneRenderer()
    try:
        rows = [(t.size, (t.center[0], t.center[1], t.size[2] / 2), 0.0) for t in spec.tables]
        rows += [(o.size, (o.pose[0], o.pose[1], spec.bottom(o) + o.size[2] / 2), o.pose[2])
                 for o in list(spec.obstacles) + list(spec.boxes)]
        for size, centre, yaw in rows:
            half = [s / 2 for s in size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=r.cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=r.cid)
            p.createMultiBody(0, col, vis, basePosition=centre, baseOrientation=(0, 0, math.sin(yaw / 2),
                                                                                  math.cos(yaw / 2)),
                              physicsClientId=r.cid)
        r.sizes = {b.name: tuple(b.size) for b in spec.boxes}
        r.poses = {b.name: (b.pose[0], b.pose[1], spec.bottom(b) + b.size[2] / 2, b.pose[2]) for b in spec.boxes}
        return {b.name: r.height_maps(b.name) for b in spec.boxes}
    finally:
        r.close()


def test_reloaded_renderer_renders_what_a_fresh_one_renders():
    shared = F.SceneRenderer()
    try:
        for spec in _scenes(2, 6) + _scenes(1, 6)[:1]:          # and back to a scene seen before
            shared.reload(spec)
            ref = _reference_maps(spec)
            with F.SceneRenderer(spec) as fresh:
                for name, img in ref.items():
                    assert np.array_equal(shared.height_maps(name), img), (spec.name, name)
                    assert np.array_equal(fresh.height_maps(name), img), (spec.name, name)
    finally:
        shared.close()


def test_show_reloads_only_for_another_scene_and_sync_hides():
    a, b = generate_scenes("cluttered", 2, 8)
    with F.SceneRenderer() as r:
        r.show(a)
        r.show(a)
        assert r.loads == 1
        r.show(b)
        assert r.loads == 2 and r.spec is b
        other = b.boxes[1].name
        r.sync({other: r.poses[other]}, hidden=(other,))
        without = dataclasses.replace(b, boxes=tuple(x for x in b.boxes if x.name != other))
        with F.SceneRenderer(without) as ref:
            assert np.array_equal(r.height_maps("box0"), ref.height_maps("box0"))


def test_shared_renderer_is_one_per_process():
    r = F.shared_renderer()
    assert F.shared_renderer() is r
    r.close()
    assert F.shared_renderer() is not r and F.shared_renderer().cid >= 0


def _conv_reference(x, w, b):
    n, c, h, wd = x.shape
    xp = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    cols = sliding_window_view(xp, (3, 3), axis=(2, 3)).transpose(0, 2, 3, 1, 4, 5).reshape(n * h * wd, c * 9)
    out = cols @ w.reshape(w.shape[0], -1).T + b
    out = np.maximum(out, 0.0).reshape(n, h // 2, 2, wd // 2, 2, -1).max(axis=(2, 4))
    return out.transpose(0, 3, 1, 2)


@pytest.mark.parametrize("shape", [(1, 2, 48, 48), (3, 16, 24, 24), (2, 24, 12, 12)])
def test_conv_gather_equals_sliding_window(shape):
    rng = np.random.default_rng(1)
    x = (rng.random(shape, dtype=np.float32) - 0.5)
    w = rng.standard_normal((8, shape[1], 3, 3)).astype(np.float32)
    b = rng.standard_normal(8).astype(np.float32)
    assert np.array_equal(nn.conv3x3_relu_pool(x, w, b), _conv_reference(x, w, b))


def test_policy_predictions_equal_the_code_before_the_speed_up():
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World
    from treetamp.world.types import DIRECTIONS

    ref = json.loads(FIXTURE.read_text())["scenes"]
    specs = {s.name: s for f in FAMILIES for s in generate_scenes(f, 2, 11)}
    worst = 0.0
    for row in ref:
        spec = specs[row["scene"]]
        with World(spec) as w:
            streams = PickStreams(w)
            pol = LearnedPolicy(w, streams)
            for box, probs in row["probs"].items():
                worst = max(worst, float(np.abs(pol.view(box)[2] - np.asarray(probs)).max()))
            for d in DIRECTIONS:
                g = streams.grasp("box0", d)
                key = f"box0 {d}"
                assert hasattr(g, "direction") == (key in row["ranks"]), key
                if key in row["ranks"]:
                    got = np.asarray(pol.rank_bases("box0", g, np.random.default_rng(7))[:16])
                    assert np.allclose(got, row["ranks"][key], atol=1e-11), (spec.name, key)
    assert worst < 1e-6


def test_grasp_position_equals_make_grasp():
    from treetamp.heuristics.oneview import grasp_position
    from treetamp.streams import grasps as G
    from treetamp.world.types import DIRECTIONS

    rng = np.random.default_rng(2)
    sizes = [tuple(float(v) for v in np.round(rng.uniform(0.01, 0.3, 3), 3)) for _ in range(300)]
    sizes += [(0.072, 0.072, 0.055), (0.05, 0.2, 0.02), (0.04, 0.04, 0.075)]     # edges of the checks
    for size in sizes:
        for d in DIRECTIONS:
            g = G.make_grasp("t", d, size)
            got = grasp_position(d, size)
            assert (g is None) == (got is None), (size, d)
            if g is not None:
                assert np.array_equal(got, np.array(g.pose[0])), (size, d)


def test_policy_with_a_session_renderer_switches_it_and_leaves_it_open():
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    specs = generate_scenes("blocked", 2, 9) + generate_scenes("open", 1, 9)
    with F.SceneRenderer() as shared:
        for spec in specs:
            with World(spec) as w:
                mine = LearnedPolicy(w, PickStreams(w), renderer=shared)
                alone = LearnedPolicy(w, PickStreams(w))          # the process's renderer
                for b in spec.boxes:
                    assert np.array_equal(mine.view(b.name)[0], alone.view(b.name)[0])
                    assert np.array_equal(mine.view(b.name)[2], alone.view(b.name)[2])
                mine.close()
                assert shared.cid >= 0 and shared.spec is spec
