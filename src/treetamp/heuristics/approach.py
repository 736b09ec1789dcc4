"""Approach-line features: what lies behind the hand of a side grasp, per direction.

A side grasp approaches along the face normal 4.5 cm above the support whatever the base, so
the hand, the wrist and the forearm occupy the line behind the tool point, low: the arm's
links hit the table top when the table goes on far behind the box, and neighbours behind it
at the pre-grasp. The ring features (reach.py) follow the line from the shoulder and cannot
see this; it was the commonest cause of the version-2 direction network's errors. Pure 2-D
geometry on the rectangles of reach.Surroundings, in the target's frame.
"""
from __future__ import annotations

import numpy as np

from treetamp.streams import grasps as G
from treetamp.world.types import DIRECTIONS, Direction

APPROACH_STEPS = np.arange(0.0, 0.62, 0.02)   # m behind the tool point along the face normal
APPROACH_NONE = 0.7                            # "nothing within the line"
# m above the tool point. Below it too (feature version 4): the wrist and the hand's body are
# ~6 cm in radius, so a neighbour whose top is just under the tool point of a tall box's
# grasp still meets them at the pre-grasp (the version-8 network's surest false positives).
APPROACH_HEIGHTS = (-0.06, -0.03, 0.0, 0.05, 0.12, 0.25)
APPROACH_WIDTHS = (0.04, 0.10)                 # m each side of the line
N_APPROACH = 2 + len(APPROACH_HEIGHTS) * len(APPROACH_WIDTHS)   # features per direction
FLOOR_COLUMN = N_APPROACH - 1


def clutter_column(height: float, width: float) -> int:
    """The column of approach_features for clutter rising `height` above the tool point within
    `width` of the line (values of APPROACH_HEIGHTS and APPROACH_WIDTHS)."""
    return 1 + APPROACH_HEIGHTS.index(height) * len(APPROACH_WIDTHS) + APPROACH_WIDTHS.index(width)


def inside_table(pts: np.ndarray, rects: np.ndarray, grow: float) -> np.ndarray:
    """(N, M) whether each 2-D point lies in each rectangle grown by `grow`."""
    cx, cy, hx, hy, yaw = (rects[:, i][None, :] for i in range(5))
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = pts[:, :1] - cx, pts[:, 1:2] - cy
    return (np.abs(c * dx + s * dy) <= hx + grow) & (np.abs(-s * dx + c * dy) <= hy + grow)


def _inside(pts: np.ndarray, rects: np.ndarray, grow: float) -> np.ndarray:
    """(N,) whether each 2-D point lies in any rectangle grown by `grow`."""
    if len(rects) == 0:
        return np.zeros(len(pts), dtype=bool)
    return inside_table(pts, rects, grow).any(axis=1)


def _first(hit: np.ndarray) -> float:
    return float(APPROACH_STEPS[np.argmax(hit)]) if hit.any() else APPROACH_NONE


def approach_features(size, bottom: float, env) -> np.ndarray:
    """(5, N_APPROACH) per side direction (zeros for +z) for a box of `size` whose bottom is
    at `bottom`, in surroundings `env` (reach.Surroundings). Columns: 0 how far behind the
    tool point the table goes on; then the distance to the first clutter rising APPROACH_HEIGHTS
    above the tool point within APPROACH_WIDTHS of the line (heights major, clutter_column);
    last (FLOOR_COLUMN) the distance to the first floor obstacle within 5 cm of it."""
    out = np.zeros((len(DIRECTIONS), N_APPROACH), dtype=np.float32)
    for di, d in enumerate(DIRECTIONS):
        g = G.make_grasp("t", d, size)
        if d is Direction.PZ or g is None:
            continue
        tcp = np.asarray(g.pose[0], dtype=np.float64)
        h = bottom + tcp[2] + size[2] / 2
        n = np.asarray(d.normal[:2], dtype=np.float64)
        pts = tcp[None, :2] + APPROACH_STEPS[:, None] * n[None]
        out[di, 0] = _first(~_inside(pts, env.floor[:env.n_tables], 0.0))
        for dz in APPROACH_HEIGHTS:
            rects = env.clutter[env.clutter_top > h + dz]
            for w in APPROACH_WIDTHS:
                out[di, clutter_column(dz, w)] = _first(_inside(pts, rects, w))
        out[di, FLOOR_COLUMN] = _first(_inside(pts, env.floor[env.n_tables:], 0.05))
    return out
