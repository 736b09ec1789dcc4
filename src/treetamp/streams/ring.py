"""The reach ring of sample-base-position, in one place: where the arm's shoulder may stand
around a grasp's tool point, and how a seed in [0, 1]^3 picks a base pose in it.

The stream maps one seed with `math` (streams/pick.py); the heuristics map many seeds or a
fixed grid of the same ring with NumPy (heuristics/reach.py, oneview.py, policy.py). Each
function takes its trigonometry as `xp` (the `math` module or `numpy`) and otherwise uses
operators only, so every caller gets the numbers it got from its own copy before, to the
bit: training data, the first view and the stream must agree exactly.
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world import robot as R

REACH = 0.85                         # m: shoulder to tool point, comfortable (max ~1.02)
MAX_REACH = 1.02                     # m: no joint values reach farther
RING_MIN = 0.30                      # m: closer than this the arm folds onto the base
SIDE_SPREAD = math.radians(70)       # base angle around a side face's normal
YAW_SPREAD = 0.35                    # rad: base yaw around "facing the target"

Ring = tuple[float, float, float, float]     # (r_min, r_max, centre angle, angle spread)


def outer_radius(dz: float) -> float:
    """The ring's outer radius for a tool point dz above the shoulder (0 beyond reach)."""
    return math.sqrt(max(REACH ** 2 - dz ** 2, 0.0))


def ring(dz: float, normal=None) -> Ring | None:
    """(r_min, r_max, centre angle, angle spread) of shoulder positions around a tool point
    dz above the shoulder, facing the horizontal face normal `normal` (x, y) of a side grasp
    (None: a top grasp, any side); None when no base height lets the arm reach it."""
    if abs(dz) >= REACH:
        return None
    r_max = outer_radius(dz)
    if r_max <= RING_MIN:
        return None
    if normal is None:
        return RING_MIN, r_max, 0.0, math.pi
    return RING_MIN, r_max, math.atan2(normal[1], normal[0]), SIDE_SPREAD


def shoulder_of(x, y, yaw, xp=math):
    """The shoulder (arm mount) of a base at (x, y, yaw)."""
    mx, my = R.MOUNT_XY
    return x + xp.cos(yaw) * mx - xp.sin(yaw) * my, y + xp.sin(yaw) * mx + xp.cos(yaw) * my


def base_of(sx, sy, yaw, xp=math):
    """The base position (x, y) whose shoulder is (sx, sy) at this yaw."""
    mx, my = R.MOUNT_XY
    return sx - (xp.cos(yaw) * mx - xp.sin(yaw) * my), sy - (xp.sin(yaw) * mx + xp.cos(yaw) * my)


def base_from_seed(tx, ty, rg: Ring, s0, s1, s2, xp=math):
    """(x, y, yaw) of the base a seed (s0, s1, s2) in [0, 1]^3 picks in ring `rg` around the
    tool point (tx, ty): s0 the radius, s1 the angle, s2 the yaw around facing the target."""
    r_min, r_max, centre, spread = rg
    r = r_min + s0 * (r_max - r_min)
    theta = centre + (2 * s1 - 1) * spread
    sx, sy = tx + r * xp.cos(theta), ty + r * xp.sin(theta)
    yaw = _wrap(theta + math.pi + (2 * s2 - 1) * YAW_SPREAD)     # the arm faces the target
    x, y = base_of(sx, sy, yaw, xp)
    return x, y, yaw


def _wrap(yaw):
    """yaw wrapped to (-pi, pi] (types.angle_diff's rule), scalars or arrays."""
    w = (yaw + math.pi) % (2 * math.pi) - math.pi
    if isinstance(w, np.ndarray):
        return np.where(w == -math.pi, math.pi, w)
    return math.pi if w == -math.pi else w
