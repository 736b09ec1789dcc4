"""The `occupied` family: the goal region is taken by another box, which must move out first.

PDDLStream's 2-D `blocked` on the robot (a pot on a small stove, and another pot to cook):
- table1 as in `place` (generate_rearrange.py): box0 within 0.25 m of an edge, nothing
  within 12 cm of it, 0-2 other boxes.
- table2 1.0-2.0 m of floor away; the region tray1 (centre 0.12-0.25 m from an edge of
  table2, so a base at that edge reaches all of it) is a square just larger than the
  larger footprint diagonal of box0 and box1 (+2-3.5 cm): box0 fits into it alone at any
  yaw, never beside box1.
- box1 stands in the middle of tray1, axis-aligned with it: the margin it leaves on each
  side is narrower than box0's narrower side plus the 1 cm a placement keeps from every
  body (streams/place.py), so no placement of box0 in tray1 is free until box1 is gone.
  Its faces are free (the region is no body), and table2 has room to set it down.

Goal (On box0 tray1). Generated like every family (generate.py's `first_valid`): one
numpy default_rng(seed) draws everything in a fixed order, every value is rounded.
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world.generate import Builder, rounded, target_box
from treetamp.world.generate_rearrange import edge_tray, second_table
from treetamp.world.scenario import Box, SceneSpec

PLACE_GAP = 0.01        # m: streams/place.PLACE_GAP (not imported: no pybullet here)


def _diag(size) -> float:
    return math.hypot(size[0], size[1])


def one_occupied(name: str, rng: np.random.Generator) -> SceneSpec | None:
    """One try at an occupied scene (generate.py's rejection loop calls it)."""
    b = Builder(rng)
    t1 = b.table("table1", 0.0, 0.0, b.u(0.9, 1.6, 2), b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2))
    target, x, y, _ = target_box(b, t1, (0.08, 0.25))
    pot = b.box_size()
    b.random_boxes(t1, int(b.rng.integers(0, 3)), 2, (x, y, 0.12))
    t2 = second_table(b, t1)
    side = rounded(max(_diag(target.size), _diag(pot)) + b.u(0.02, 0.035))
    # Beside the pot, box0 must not fit: the margin each side is narrower than its narrow side.
    if (side - min(pot[:2])) / 2 >= min(target.size[:2]) + PLACE_GAP:
        return None
    tray = edge_tray(b, t2, side, side)
    if tray is None:
        return None
    b.regions.append(tray)
    yaw = rounded(int(b.rng.integers(2)) * math.pi / 2)
    box1 = Box("box1", t2.name, (tray.center[0], tray.center[1], yaw), pot)
    if not b.fits(box1, 0.02):
        return None
    b.boxes.insert(1, box1)
    b.goal = "(On box0 tray1)"
    return b.robot_start(name, "occupied")
