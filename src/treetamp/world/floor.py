"""The floor as the driving base sees it: a World's solids as planar rectangles, the robot's
outline at its current arm, and a planar base path, checked once in the simulator where the
plane cannot vouch for it.

The rectangles are read from the World's current state (boxes where they are now, the
held box left out: it rides with the hand). Every solid whose bottom is below the robot's
top counts, also boxes on tables (they lie inside their table's outline, so that costs
nothing and covers a box that overhangs an edge). With the arm tucked the outline is the
footprint square grown by the collision margin: the tucked arm folds inside it (robot.py).
With any other arm or a held box the outline is the rectangle round every link's and the
box's bounding box, which is conservative (it ignores heights); the final simulator
check decides either way.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pybullet as p

from treetamp.world import robot as R
from treetamp.world.checks import ROBOT_HEIGHT
from treetamp.world.collision import MARGIN
from treetamp.world.motion import edge_free, interpolate
from treetamp.world.planar import Footprint, PlanarFailure, Rect, footprint_hits, plan

PAD = 0.001        # m beyond the collision margin, so a path that grazes a grown obstacle
                   # is still clear of the simulator's margin after rounding
# Smaller pads for ends that lie within PAD of the margin, down to below it: pybullet's own
# margin test is good to ~0.1 mm (it passed a base 2.95 mm from a table's side).
PAD_RETRIES = (PAD / 4, 0.0, -PAD / 4)


def floor_rects(world, top: float = ROBOT_HEIGHT) -> tuple[Rect, ...]:
    """Every solid of the world whose bottom lies below `top`, as a floor rectangle."""
    spec = world.spec
    out = [Rect(t.name, t.center[0], t.center[1], 0.0, t.size[0] / 2, t.size[1] / 2) for t in spec.tables]
    out += [Rect(o.name, o.pose[0], o.pose[1], o.pose[2], o.size[0] / 2, o.size[1] / 2)
            for o in spec.obstacles if spec.bottom(o) < top]
    held = world.held[0] if world.held is not None else None
    for name, (x, y, z, yaw) in world.box_poses.items():
        sx, sy, sz = world.sizes[name]
        if name != held and z - sz / 2 < top:
            out.append(Rect(name, x, y, yaw, sx / 2, sy / 2))
    return tuple(out)


def robot_footprint(world, arm, clearance: float = MARGIN + PAD) -> Footprint:
    """The robot's outline in its base frame with `arm`, grown by `clearance`."""
    half = R.BASE_SIZE[0] / 2 + clearance
    square = Footprint(0.0, 0.0, half, R.BASE_SIZE[1] / 2 + clearance)
    tucked = max(abs(a - b) for a, b in zip(arm, R.TUCKED)) < 1e-9
    if tucked and world.held is None:
        return square
    # Bounding boxes at the base origin, yaw 0: axis-aligned there = in the base frame.
    world.set_robot((0.0, 0.0, 0.0), arm)
    world.place_held((0.0, 0.0, 0.0), arm)
    boxes = [p.getAABB(world.robot, link, physicsClientId=world.cid)
             for link in range(-1, len(world.model.link_names))]
    if world.held is not None:
        boxes.append(p.getAABB(world.bodies[world.held[0]], physicsClientId=world.cid))
    world.sync()
    lo = np.min([b[0][:2] for b in boxes], axis=0) - clearance
    hi = np.max([b[1][:2] for b in boxes], axis=0) + clearance
    lo = np.minimum(lo, (-square.hx, -square.hy))
    hi = np.maximum(hi, (square.hx, square.hy))
    c, h = (lo + hi) / 2, (hi - lo) / 2
    return Footprint(float(c[0]), float(c[1]), float(h[0]), float(h[1]))


def plan_base_path(world, a: np.ndarray, b: np.ndarray, arm, free: Callable[[np.ndarray], bool],
                   diff, resolution: np.ndarray) -> list[np.ndarray] | None:
    """Waypoints a..b: the straight line if its densified points are free in the plane, else
    the planar path; then every point the replay will check (densify at `resolution`) is
    checked once with `free` (the simulator). None when the plane has no path or the
    simulator disagrees: the caller falls back to sampling."""
    rects = floor_rects(world)
    foot = robot_footprint(world, arm)
    exact = (foot.cx, foot.cy, foot.hx) == (0.0, 0.0, R.BASE_SIZE[0] / 2 + MARGIN + PAD)
    ends, base = np.array([a, b]), foot
    for pad in PAD_RETRIES:
        # An end the simulator found free may lie within PAD of an obstacle's margin: the
        # pad shrinks until both ends are free (the final check is the judge), so such ends
        # do not send the query to RRT-Connect.
        if (footprint_hits(ends, rects, foot) < 0).all():
            break
        foot = Footprint(base.cx, base.cy, base.hx - PAD + pad, base.hy - PAD + pad)
    line = [a] + interpolate(a, b, diff, resolution)
    if (footprint_hits(np.array(line), rects, foot) < 0).all():
        path = [a, b]
    elif not exact and edge_free(a, b, free, diff, resolution):
        return [a, b]          # the outline is only a bound there: the simulator has the last word
    else:
        found = plan(a, b, rects, foot)
        if isinstance(found, PlanarFailure):
            return None
        path = [np.array(q) for q in found.waypoints]
        path[0], path[-1] = a, b
    # Every point the replay checks clear in the plane with the whole pad: the outline holds
    # every link and the held box (the tucked arm folds inside the square, below
    # ROBOT_HEIGHT; another arm may rise above it, so then every solid counts), each solid
    # is taken as infinitely tall, and the arm does not move while driving, so PyBullet
    # could only agree (it did on all 231 queries measured when this planner came in). An
    # end found free only within the pad (a shrunk outline) still goes to the simulator.
    if foot == base and _clear_in_plane(path, rects if exact else floor_rects(world, math.inf),
                                        foot, diff, resolution):
        return path
    ok = all(edge_free(u, v, free, diff, resolution) for u, v in zip(path, path[1:]))
    return path if ok else None


def _clear_in_plane(path, rects, foot: Footprint, diff, resolution) -> bool:
    """Every densified point of the path (the replay's checks) clear of `rects` in the plane."""
    pts = [path[0]] + [q for u, v in zip(path, path[1:]) for q in interpolate(u, v, diff, resolution)]
    return bool((footprint_hits(np.array(pts), rects, foot) < 0).all())
