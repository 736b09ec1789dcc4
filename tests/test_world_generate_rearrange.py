"""Rearrangement scene families (place, rearrange, packing): deterministic, valid, and
built so that the goal is reachable (rearrange: only after the blockers are moved)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from treetamp.world.checks import scene_problems
from treetamp.world.generate import FAMILIES, generate_scenes
from treetamp.world.generate_rearrange import PACK_GAP, packing_layout, packing_scenes
from treetamp.world.geometry import Solid, planar_penetration
from treetamp.world.goals import parse_goal
from treetamp.world.scenario import load_scenario_text, scene_to_yaml

NEW = ("place", "rearrange", "packing")


def _fp(item, pad: float = 0.0) -> Solid:
    return Solid(item.name, item.pose[0], item.pose[1], item.pose[2],
                 item.size[0] / 2 + pad, item.size[1] / 2 + pad, 0.0, 1.0)


def _table_gap(a, b) -> float:
    """Floor between two axis-aligned tables (the larger of the x and y separations)."""
    dx = abs(a.center[0] - b.center[0]) - (a.size[0] + b.size[0]) / 2
    dy = abs(a.center[1] - b.center[1]) - (a.size[1] + b.size[1]) / 2
    return max(dx, dy)


def test_families_listed():
    assert FAMILIES == ("open", "blocked", "unreachable", "cluttered", "place", "rearrange", "packing",
                        "kitchen", "sorting", "clutter", "distractors", "nonmonotonic", "occupied", "stacking")


@pytest.mark.parametrize("family", NEW)
def test_deterministic_valid_and_round_trip(family):
    a = generate_scenes(family, 6, 3)
    assert [scene_to_yaml(s) for s in a] == [scene_to_yaml(s) for s in generate_scenes(family, 6, 3)]
    assert [scene_to_yaml(s) for s in a] != [scene_to_yaml(s) for s in generate_scenes(family, 6, 4)]
    for i, spec in enumerate(a):
        assert spec.name == f"{family}-3-{i:03d}" and spec.family == family
        assert scene_problems(spec, {}) == []
        back = load_scenario_text(scene_to_yaml(spec))
        assert dataclasses.replace(back, source=spec.source) == spec


@pytest.mark.parametrize("family", NEW)
def test_goals(family):
    for spec in generate_scenes(family, 8, 0):
        facts = parse_goal(spec.goal)
        if family == "place":
            assert spec.goal == "(On box0 tray1)"
        elif family == "rearrange":
            assert spec.goal == "(Holding box0)" and not spec.regions
        else:
            n = len(spec.boxes)
            assert 3 <= n <= 5
            assert facts == tuple(("on", f"box{i}", "tray1") for i in range(n))
        if family != "rearrange":
            assert [r.name for r in spec.regions] == ["tray1"] and spec.regions[0].on == "table2"


@pytest.mark.parametrize("family", ["place", "packing"])
def test_second_table_behind_a_passage_and_tray_near_its_edge(family):
    for spec in generate_scenes(family, 10, 1):
        t1, t2 = spec.tables
        assert 1.0 - 0.002 <= _table_gap(t1, t2) <= 2.0 + 0.002
        g = spec.regions[0]
        assert not [b for b in spec.boxes if b.on == "table2"]           # the tray starts empty
        edge = min(t2.size[0] / 2 - abs(g.center[0] - t2.center[0]),
                   t2.size[1] / 2 - abs(g.center[1] - t2.center[1]))
        assert 0.12 - 0.002 <= edge <= 0.25 + 0.002
        assert 0.15 <= min(g.size) and max(g.size) <= 0.3


def test_packing_tray_fits_its_boxes():
    specs = generate_scenes("packing", 10, 2) + packing_scenes(4, 5, n_boxes=5)
    assert {len(s.boxes) for s in specs[-4:]} == {5}
    assert [s.name for s in specs[-4:]] == [f"packing5-5-{i:03d}" for i in range(4)]
    for spec in specs:
        g = spec.regions[0]
        assert sum(b.size[0] * b.size[1] for b in spec.boxes) < g.size[0] * g.size[1]
        assert all(math.hypot(b.size[0], b.size[1]) <= min(g.size) for b in spec.boxes)
        layout = packing_layout(spec)
        assert layout is not None and len(layout) == len(spec.boxes)
        placed = [Solid(k, x, y, yaw, spec.box(k).size[0] / 2, spec.box(k).size[1] / 2, 0, 1)
                  for k, x, y, yaw in layout]
        rect = (g.center[0] - g.size[0] / 2, g.center[1] - g.size[1] / 2,
                g.center[0] + g.size[0] / 2, g.center[1] + g.size[1] / 2)
        for i, s in enumerate(placed):
            assert all(rect[0] <= cx <= rect[2] and rect[1] <= cy <= rect[3] for cx, cy in s.corners())
            for o in placed[i + 1:]:
                assert planar_penetration(s, o) <= -PACK_GAP + 1e-9
        # and on table1 the boxes start 12 cm apart, within 0.25 m of an edge
        t1 = spec.tables[0]
        for i, b in enumerate(spec.boxes):
            assert b.on == "table1"
            assert min(t1.size[0] / 2 - abs(b.pose[0]), t1.size[1] / 2 - abs(b.pose[1])) <= 0.25
            for o in spec.boxes[i + 1:]:
                assert planar_penetration(_fp(b), _fp(o)) <= -0.12 + 1e-9


def _front(spec):
    """box0's free face: (outward normal, the strip in front of it up to the table edge, face
    centre). The only side face with no static obstacle within 10 cm in front."""
    b0 = spec.box("box0")
    t = spec.tables[0]
    free = []
    for k in range(4):
        yaw = b0.pose[2] + k * math.pi / 2
        n = (math.cos(yaw), math.sin(yaw))
        ext = b0.size[k % 2] / 2
        lat = b0.size[(k + 1) % 2] / 2
        # distance from the face to the table edge along n
        to_edge = min((t.size[0] / 2 - s * b0.pose[0]) / (s * n[0]) if abs(n[0]) > 1e-6 and s * n[0] > 0
                      else math.inf for s in (1, -1))
        to_edge = min(to_edge, min((t.size[1] / 2 - s * b0.pose[1]) / (s * n[1])
                                   if abs(n[1]) > 1e-6 and s * n[1] > 0 else math.inf for s in (1, -1)))
        depth = min(0.10, to_edge - ext)
        if depth <= 0.005:
            continue
        mid = ext + 0.005 + (depth - 0.005) / 2
        strip = Solid("strip", b0.pose[0] + n[0] * mid, b0.pose[1] + n[1] * mid, yaw,
                      (depth - 0.005) / 2, lat + 0.02, 0, 1)
        if not any(planar_penetration(strip, _fp(o)) > 0 for o in spec.obstacles):
            free.append((n, strip, (b0.pose[0] + n[0] * ext, b0.pose[1] + n[1] * ext), to_edge - ext))
    return free


def _ahead(n, face, item) -> float:
    """How far in front of the face (along n) the item's nearest point is."""
    return min((cx - face[0]) * n[0] + (cy - face[1]) * n[1] for cx, cy in _fp(item).corners())


def test_rearrange_blockers_stand_in_front_of_the_only_free_face():
    """The boxes in front of box0 are box1, or box1 and box2 (other boxes are named on
    from there: a scene with one blocker may have an unrelated box2 elsewhere)."""
    specs = generate_scenes("rearrange", 30, 0)
    fronts = []
    assert any(o.name == "shelf" for s in specs for o in s.obstacles)
    assert not all(any(o.name == "shelf" for o in s.obstacles) for s in specs)
    for spec in specs:
        free = _front(spec)
        assert len(free) == 1, spec.name
        n, strip, face, to_edge = free[0]
        lane = Solid("lane", face[0] + n[0] * (0.005 + to_edge) / 2, face[1] + n[1] * (0.005 + to_edge) / 2,
                     strip.yaw, (to_edge - 0.005) / 2, strip.hy, 0, 1)
        ahead = [b.name for b in spec.boxes if b.name != "box0" and planar_penetration(lane, _fp(b)) > 0]
        assert ahead in (["box1"], ["box1", "box2"]), spec.name
        fronts.append(len(ahead))
        b1 = spec.box("box1")
        assert planar_penetration(strip, _fp(b1)) > 0, spec.name
        assert 0.0 < _ahead(n, face, b1) <= 0.08, spec.name
        if len(ahead) == 2:
            b2 = spec.box("box2")
            # beside box1 (within 8 cm of box0) or behind it (within 8 cm of box1's front)
            front1 = max((cx - face[0]) * n[0] + (cy - face[1]) * n[1] for cx, cy in _fp(b1).corners())
            assert _ahead(n, face, b2) <= 0.08 or 0 < _ahead(n, face, b2) - front1 <= 0.08, spec.name
        # no static item anywhere between the face and the table edge
        assert not any(planar_penetration(lane, _fp(o)) > 0 for o in spec.obstacles), spec.name
    assert 1 in fronts and 2 in fronts


def test_rearrange_tables_keep_a_free_square_for_the_blockers():
    for spec in generate_scenes("rearrange", 10, 4):
        t = spec.tables[0]
        solids = [_fp(o) for o in spec.obstacles if o.on == "table1"] + [_fp(b) for b in spec.boxes]
        found = False
        hx, hy = t.size[0] / 2 - 0.125, t.size[1] / 2 - 0.125
        for x in np.arange(-hx, hx + 1e-9, 0.01):
            for y in np.arange(-hy, hy + 1e-9, 0.01):
                if min(hx - abs(x), hy - abs(y)) > 0.35 - 0.25:
                    continue                                  # the square reaches past 0.35 m
                sq = Solid("sq", t.center[0] + x, t.center[1] + y, 0.0, 0.125, 0.125, 0, 1)
                if all(planar_penetration(sq, s) <= 0 for s in solids):
                    found = True
                    break
            if found:
                break
        assert found, spec.name


def test_rearrange_target_graspable_only_once_the_blockers_are_gone():
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World
    from treetamp.world.types import DIRECTIONS

    def feasible(spec, obj):
        with World(spec) as w:
            ps = PickStreams(w)
            return [d for d in DIRECTIONS
                    if ps.direction_feasible(obj, d, np.random.default_rng(0), bases=20)[0]]

    for spec in generate_scenes("rearrange", 3, 0):
        blockers = [b.name for b in spec.boxes if b.name in ("box1", "box2")]
        assert feasible(spec, "box0") == [], spec.name
        cleared = dataclasses.replace(spec, boxes=tuple(b for b in spec.boxes if b.name not in blockers))
        assert feasible(cleared, "box0"), spec.name
        # the outer blocker is graspable as the scene stands
        assert feasible(spec, blockers[-1]), spec.name
