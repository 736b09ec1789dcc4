"""The scene as it stands at a node of the plan, for the learned policy to look at.

The networks read a SceneSpec (its height maps, reach features and ring grid). After boxes
moved, the view of the next target must show them where they are now: `scene_now` writes
the World's current box poses into a spec (the held box left out, or standing at the
Placement it is being carried to). `placement_scores` ranks placement seeds by geometry:
the learned networks were trained on picks, and a placement's cost is mostly its room.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from treetamp.world.geometry import Solid
from treetamp.world.goals import surface_rect, table_under
from treetamp.world.placing import placements_from_seeds
from treetamp.world.scenario import Box

POSE_TOL = 1e-6
STAND_TOL = 0.003       # m: a box's bottom this near another's top stands on it
ASIDE_CLEAR = 0.15      # m of room round a box set aside that counts fully
EDGE_REACH = 0.25       # m from the table edge the arm reaches comfortably (RING from a base)
HUG = 0.03              # m: in a region, how close to its border (or a box) a placement hugs


def scene_now(world, place=None):
    """world.spec with every box at its current pose; the held box is left out. With `place`
    (a Placement), its box stands there: the held box where it is carried to, or a box not
    yet picked where a later step of the plan sets it down. The spec itself when nothing
    moved or is held."""
    spec = world.spec
    held = world.held[0] if world.held is not None else None
    moving = place.obj if place is not None else held
    boxes, changed = [], moving is not None
    standing = {n: q for n, q in world.box_poses.items() if n not in (held, moving)}
    for b in spec.boxes:
        if b.name == moving and place is not None:
            boxes.append(replace(b, on=_placed_on(spec, place.surface), pose=(place.x, place.y, place.yaw)))
            continue
        if b.name == held:
            continue
        x, y, z, yaw = world.box_poses[b.name]
        if max(abs(x - b.pose[0]), abs(y - b.pose[1]), abs(z - _centre_z(spec, b)),
               abs(math.remainder(yaw - b.pose[2], 2 * math.pi))) <= POSE_TOL:
            boxes.append(b)
            continue
        changed = True
        boxes.append(Box(b.name, _support(spec, standing, b, x, y, z - b.size[2] / 2), (x, y, yaw), b.size))
    return replace(spec, boxes=tuple(boxes)) if changed else spec


def _centre_z(spec, b: Box) -> float:
    return spec.bottom(b) + b.size[2] / 2


def _placed_on(spec, surface: str) -> str:
    """What a box set down at a Placement on `surface` stands on: the box itself for a
    stack placement (sample-stack-pose names the box below), else the table of the region."""
    if surface in {b.name for b in spec.boxes}:
        return surface
    return surface_rect(spec, surface)[0]


def _support(spec, standing, b: Box, x: float, y: float, bottom: float) -> str:
    """The support of box b moved to (x, y) with its bottom at `bottom`: a box standing now
    whose top is there and whose footprint holds (x, y) (a box set on a stack), else the
    table under (x, y), else what it stood on. Its height (spec.bottom) then follows."""
    for name, (ox, oy, oz, oyaw) in standing.items():
        if name == b.name:
            continue
        sx, sy, sz = spec.box(name).size
        c, s = math.cos(oyaw), math.sin(oyaw)
        u, v = c * (x - ox) + s * (y - oy), -s * (x - ox) + c * (y - oy)
        if abs(oz + sz / 2 - bottom) <= STAND_TOL and abs(u) <= sx / 2 and abs(v) <= sy / 2:
            return name
    under = table_under(spec, x, y)
    return under.name if under else b.on


def rooms(mes: list[Solid], others: list[Solid]) -> np.ndarray:
    """(len(mes),) min(gap(me, o) for o in others) per rectangle of `mes` (1.0 with no
    others), every pair at once: geometry.planar_penetration's corner projections, the same
    floating-point operations in the same order, so the values are equal to the bit. A
    filled table asks 128 seeds x 20 boxes per ranking (11 ms one pair at a time)."""
    if not others:
        return np.ones(len(mes))
    if not mes:
        return np.zeros(0)
    ca, aa = _corners_axes(mes)                      # (n, 4, 2), (n, 2, 2)
    cb, ab = _corners_axes(others)                   # (m, 4, 2), (m, 2, 2)
    depth = np.full((len(mes), len(others)), np.inf)
    for k in range(2):
        for own, other, axis, mine_first in ((ca, cb, aa[:, k], True), (cb, ca, ab[:, k], False)):
            # Project both rectangles of every pair on the k-th axis of one of them.
            ox, oy = axis[:, 0][:, None], axis[:, 1][:, None]
            p_own = own[:, :, 0] * ox + own[:, :, 1] * oy                               # (r, 4)
            p_other = other[None, :, :, 0] * ox[:, :, None] + other[None, :, :, 1] * oy[:, :, None]
            lo_own, hi_own = p_own.min(axis=1)[:, None], p_own.max(axis=1)[:, None]    # (r, 1)
            lo_o, hi_o = p_other.min(axis=2), p_other.max(axis=2)                      # (r, s)
            d = np.minimum(hi_own, hi_o) - np.maximum(lo_own, lo_o)
            depth = np.minimum(depth, d if mine_first else d.T)
    return np.maximum(0.0, -depth).min(axis=1)


def _corners_axes(solids: list[Solid]) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([s.corners() for s in solids], dtype=np.float64),
            np.array([s.axes() for s in solids], dtype=np.float64))


def placement_scores(spec, obj: str, size, surface: str, seeds: np.ndarray) -> np.ndarray:
    """(n,) preference for each placement seed of box `obj` on `surface` (0: never).

    On a table (setting a box aside): room round it, up to ASIDE_CLEAR, times closeness to
    the table's edge (beyond EDGE_REACH the arm reaches it from fewer bases). In a region
    (packing): hugging its border or the boxes already there, so the middle stays free for
    the boxes still to come. Seeds whose box would touch another body score 0. `spec` is
    the scene now (scene_now: the box in the hand is not in it), `size` the box's."""
    table, (x0, y0, x1, y1) = surface_rect(spec, surface)
    t = next(t for t in spec.tables if t.name == table)
    sx, sy, _ = size
    others = [Solid(o.name, o.pose[0], o.pose[1], o.pose[2], o.size[0] / 2, o.size[1] / 2, 0.0, 0.0)
              for o in list(spec.boxes) + list(spec.obstacles)
              if o.name != obj and o.on == table]
    aside = surface == table
    out = np.zeros(len(seeds))
    placed = list(enumerate(placements_from_seeds(spec, obj, surface, seeds, size)))
    placed = [(i, Solid(obj, got[0], got[1], got[3], sx / 2, sy / 2, 0.0, 0.0)) for i, got in placed
              if got is not None]
    room_of = rooms([me for _, me in placed], others)
    for (i, me), room in zip(placed, room_of.tolist()):
        x, y = me.x, me.y
        if room <= 0.01:
            continue
        if aside:
            edge = min(x - (t.center[0] - t.size[0] / 2), (t.center[0] + t.size[0] / 2) - x,
                       y - (t.center[1] - t.size[1] / 2), (t.center[1] + t.size[1] / 2) - y)
            out[i] = min(room, ASIDE_CLEAR) / ASIDE_CLEAR * math.exp(-max(0.0, edge - EDGE_REACH) / 0.1)
        else:
            border = min(min(cx - x0, x1 - cx, cy - y0, y1 - cy) for cx, cy in me.corners())
            out[i] = math.exp(-max(0.0, min(border, room)) / HUG)
    return out
