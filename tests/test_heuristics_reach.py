"""The exact reach-ring features: the footprint test against the simulator, known rings, turns."""
import math

import numpy as np
import pytest

from treetamp.heuristics import features as F
from treetamp.heuristics import approach as AP
from treetamp.heuristics import reach as RC
from treetamp.world.generate import generate_scenes
from treetamp.world.scenario import Box, Obstacle, SceneSpec, Table
from treetamp.world.types import DIRECTIONS


def _edge_scene(table_x: float = 1.0) -> SceneSpec:
    """box0 4 cm inside the +x edge of a table; a floor pillar in front of its -y side."""
    return SceneSpec("r", "t", (-2.0, 0.0, 0.0), (Table("table1", (0.0, 0.0), (2 * table_x, 1.0, 0.7)),),
                     (Obstacle("pillar", "floor", (table_x + 0.3, -0.9, 0.0), (0.6, 0.6, 1.0)),),
                     (Box("box0", "table1", (table_x - 0.04, 0.0, 0.0), (0.05, 0.05, 0.12)),), "(Holding box0)")


def test_overlap_known_cases():
    rects = np.array([[0.0, 0.0, 0.5, 0.5, 0.0]])
    bases = np.array([[0.0, 0.0, 0.0], [0.76, 0.0, 0.0], [0.74, 0.0, 0.0], [0.84, 0.0, math.pi / 4]])
    # touching at 0.75; a 45 deg square reaches 0.354 m: its corner overlaps at 0.84 - 0.354 < 0.5
    assert RC.overlaps(bases, rects).tolist() == [True, False, True, True]
    assert not RC.overlaps(np.array([[0.9, 0.0, math.pi / 4]]), rects)[0]


def test_over_table_length():
    rects = np.array([[0.0, 0.0, 0.5, 0.5, 0.0], [3.0, 0.0, 0.2, 0.2, 0.0]])
    a = np.array([[-1.0, 0.0], [0.0, 0.2], [-1.0, -0.7], [-1.0, -1.0]])
    length = RC.over_length(a, np.array([0.0, 0.0]), rects)
    assert length == pytest.approx([0.5, 0.2, 0.5 * math.hypot(1.0, 0.7), 0.5 * math.sqrt(2)])


def test_footprint_agrees_with_the_simulator():
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    spec = generate_scenes("cluttered", 1, 3)[0]
    rects = RC.floor_rects(spec)
    box = spec.boxes[0]
    agree = n = wrong_free = 0
    with World(spec) as w:
        cc = PickStreams(w).cc
        c, s = math.cos(box.pose[2]), math.sin(box.pose[2])
        for d in DIRECTIONS[1:]:
            g = RC.G.make_grasp("t", d, box.size)
            tcp = np.array(g.pose[0])
            tcp[2] += box.size[2] / 2
            bases = RC.ring_candidates(tcp, spec.bottom(box), d)[0][::5]
            free = ~RC.overlaps(bases, RC.rects_in_frame(rects, box.pose))
            for q, f in zip(bases, free):
                world_q = (box.pose[0] + c * q[0] - s * q[1], box.pose[1] + s * q[0] + c * q[1], q[2] + box.pose[2])
                hit = cc.base_check(world_q) is not None
                agree += (not hit) == f
                wrong_free += hit and f
                n += 1
    # The footprint keeps the simulator's margin: nothing free here hits there.
    assert n > 300 and agree / n > 0.98 and wrong_free == 0


def test_known_rings():
    f = RC.target_reach_features(_edge_scene(), "box0")
    px, nx, py, ny = (DIRECTIONS.index(d) for d in DIRECTIONS[1:])
    assert f.shape == (5, RC.N_REACH) and np.all(f[:, 0] == 1)
    assert f[px, 1] > 0.5                     # outward face: most of its ring is free floor
    assert f[nx, 1] < 0.05                    # inward face: its ring lies over the table
    assert f[ny, 1] < f[py, 1]                # the pillar takes part of the -y side's ring
    # a box 1.2 m inside a large table: no side has any free base
    big = SceneSpec("b", "t", (-3.0, 0.0, 0.0), (Table("table1", (0.0, 0.0), (2.4, 2.4, 0.7)),), (),
                    (Box("box0", "table1", (0.0, 0.0, 0.3), (0.05, 0.05, 0.12)),), "(Holding box0)")
    assert np.all(RC.target_reach_features(big, "box0")[:, 1] == 0)


def test_clutter_in_the_forearm_corridor():
    """A tall box between the table edge and the target closes the corridors straight ahead,
    not the floor: the free fraction stays, the clear-corridor fraction drops."""
    s = _edge_scene()
    target = Box("box0", "table1", (0.7, 0.0, 0.0), (0.05, 0.05, 0.12))
    wall = Box("box1", "table1", (0.85, 0.0, 0.0), (0.06, 0.3, 0.3))
    plain = SceneSpec(s.name, s.family, s.robot_base, s.tables, s.obstacles, (target,), s.goal)
    walled = SceneSpec(s.name, s.family, s.robot_base, s.tables, s.obstacles, (target, wall), s.goal)
    a, b = RC.target_reach_features(plain, "box0"), RC.target_reach_features(walled, "box0")
    px = 1
    assert a[px, 1] == b[px, 1] > 0.2
    assert a[px, 16] == 1.0 and a[px, 18] == 1.0
    assert b[px, 16] < 0.6 and b[px, 18] < 0.6


def test_quarter_turn_permutes_directions():
    a = RC.target_reach_features(_edge_scene(), "box0")
    turned = _edge_scene()
    # the same scene with the box turned by -90 deg is the scene turned by +90 deg about it
    b0 = turned.boxes[0]
    turned = SceneSpec(turned.name, turned.family, turned.robot_base, turned.tables, turned.obstacles,
                       (Box("box0", "table1", (b0.pose[0], b0.pose[1], -math.pi / 2), b0.size),), turned.goal)
    b = RC.target_reach_features(turned, "box0")
    assert np.allclose(F.rotate_reach(a, 1), b, atol=1e-5)


def test_approach_line_behind_the_hand():
    """box0 sits 4 cm inside the +x edge: behind a +x grasp the table ends at once, behind a
    -x grasp it goes on past the line's end; a tall box 15 cm behind the +x face is seen at
    that distance, not before."""
    s = _edge_scene()
    target = Box("box0", "table1", (0.7, 0.0, 0.0), (0.05, 0.05, 0.12))
    wall = Box("box1", "table1", (0.85, 0.0, 0.0), (0.06, 0.3, 0.3))
    walled = SceneSpec(s.name, s.family, s.robot_base, s.tables, s.obstacles, (target, wall), s.goal)
    a = RC.target_reach_features(s, "box0")[:, RC.N_RING:]
    b = RC.target_reach_features(walled, "box0")[:, RC.N_RING:]
    px, nx = 1, 2
    assert np.all(a[0] == 0)                                  # +z: no line behind the hand
    assert a[px, 0] <= 0.06 and a[nx, 0] == AP.APPROACH_NONE
    assert np.all(a[px, 1:AP.FLOOR_COLUMN] == AP.APPROACH_NONE)
    col = AP.clutter_column
    narrow, wide = AP.APPROACH_WIDTHS
    # the wall's near face is 0.85 - 0.03 - (0.7 + 0.025 - 0.02) = 0.115 m behind the tool point
    assert 0.06 <= b[px, col(0.0, narrow)] <= 0.12
    assert b[px, col(0.0, wide)] < b[px, col(0.0, narrow)]    # the wider corridor meets it first
    assert b[px, 0] == pytest.approx(0.3)                     # the table ends at x = 1.0
    # its top (1.0 m) is 0.24 m above the tool point (box centre, 0.76 m): under the last height
    assert b[px, col(0.12, narrow)] == b[px, col(0.0, narrow)] == b[px, col(-0.06, narrow)]
    assert b[px, col(0.25, narrow)] == AP.APPROACH_NONE
    assert b[px, AP.FLOOR_COLUMN] == a[px, AP.FLOOR_COLUMN]


def test_approach_line_sees_a_lower_neighbour():
    """A tall box is grasped at mid-height: a neighbour 10 cm behind whose top is 1 cm under
    the tool point is invisible to the heights at and above it and seen by those below."""
    s = _edge_scene()
    target = Box("box0", "table1", (0.7, 0.0, 0.0), (0.05, 0.05, 0.16))
    low = Box("box1", "table1", (0.8, 0.0, 0.0), (0.05, 0.05, 0.07))
    spec = SceneSpec(s.name, s.family, s.robot_base, s.tables, s.obstacles, (target, low), s.goal)
    f = RC.target_reach_features(spec, "box0")[:, RC.N_RING:]
    px, narrow = 1, AP.APPROACH_WIDTHS[0]
    assert f[px, AP.clutter_column(0.0, narrow)] == AP.APPROACH_NONE
    # its near face: 0.8 - 0.025 - (0.7 + 0.025 - 0.02) = 0.07 m behind the tool point, grown
    # by the 4 cm width: the first step past 0.03 m
    assert f[px, AP.clutter_column(-0.03, narrow)] == pytest.approx(0.04)
    assert f[px, AP.clutter_column(-0.06, narrow)] == pytest.approx(0.04)


def test_ring_grid_and_summary():
    spec = _edge_scene()
    grid = RC.ring_grid(spec, "box0")
    assert grid.shape == (5, RC.N_GRID, RC.N_CANDIDATE)
    px, nx = 1, 2
    assert grid[px, :, 0].mean() > 0.5 and grid[nx, :, 0].mean() < 0.05    # as the ring features say
    assert abs(RC.grasp_yaw(DIRECTIONS[px], (0.05, 0.05, 0.12))) == pytest.approx(math.pi)
    # the wrist's turn seen from the base: a base facing the box from +x heads along -x
    facing = np.abs(grid[px, :, 13] - 1.0) < 0.1
    assert facing.any() and np.all(np.abs(grid[px, facing, 14]) < 0.5)
    p = np.zeros((2, RC.N_GRID))
    p[0, 7] = 0.9
    p[1, :20] = 0.3
    out = RC.summarise(p)
    assert out[0] == pytest.approx([0.9, 0.3, 0.09, 1 / RC.N_GRID, 1 / RC.N_GRID, -math.log(0.1) / 10], abs=1e-6)
    assert out[1] == pytest.approx([0.3, 0.3, 0.3, 0.0, 20 / RC.N_GRID, -20 * math.log(0.7) / 10], abs=1e-6)
