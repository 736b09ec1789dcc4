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

from treetamp.world.geometry import Solid, gap
from treetamp.world.goals import surface_rect, table_under
from treetamp.world.placing import placement_from_seed
from treetamp.world.scenario import Box

POSE_TOL = 1e-6
ASIDE_CLEAR = 0.15      # m of room round a box set aside that counts fully
EDGE_REACH = 0.25       # m from the table edge the arm reaches comfortably (RING from a base)
HUG = 0.03              # m: in a region, how close to its border (or a box) a placement hugs


def scene_now(world, place=None):
    """world.spec with every box at its current pose; the held box is left out, or, with
    `place` (its Placement), stands there. The spec itself when nothing moved or is held."""
    spec = world.spec
    held = world.held[0] if world.held is not None else None
    boxes, changed = [], held is not None
    for b in spec.boxes:
        if b.name == held:
            if place is not None and place.obj == b.name:
                table = surface_rect(spec, place.surface)[0]
                boxes.append(replace(b, on=table, pose=(place.x, place.y, place.yaw)))
            continue
        x, y, _, yaw = world.box_poses[b.name]
        if max(abs(x - b.pose[0]), abs(y - b.pose[1]), abs(math.remainder(yaw - b.pose[2], 2 * math.pi))) <= POSE_TOL:
            boxes.append(b)
            continue
        changed = True
        under = table_under(spec, x, y)
        boxes.append(Box(b.name, under.name if under else b.on, (x, y, yaw), b.size))
    return replace(spec, boxes=tuple(boxes)) if changed else spec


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
    for i, seed in enumerate(seeds):
        got = placement_from_seed(spec, obj, surface, seed, size)
        if got is None:
            continue
        x, y, _, yaw = got
        me = Solid(obj, x, y, yaw, sx / 2, sy / 2, 0.0, 0.0)
        room = min((gap(me, o) for o in others), default=1.0)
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
