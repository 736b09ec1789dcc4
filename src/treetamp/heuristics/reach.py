"""Exact reach-ring features: where around a target the base could stand, per grasp direction.

A direction is feasible when some base pose in the ring of sample-base-position (streams/ring.py:
shoulder radius RING_MIN..r_max around the tool point, angle within SIDE_SPREAD of the face
normal, yaw within YAW_SPREAD of facing it) has a free footprint and IK succeeds there. The
height maps show table edges to 7 cm only, and the base's collision is decided to a few cm, so
the direction head also gets the ring itself, scored in exact 2-D geometry: the footprint (an
oriented square) against the footprints of the floor-standing furniture (tables, floor
obstacles). Nothing here touches the simulator: these are the same rectangles the scene file
states. Three views of it: the ring summarised per direction (reach_features), the line
behind the hand along the approach (approach.py), and every pose of the ring's grid one
by one (candidate_features, ring_grid) for the base network to score.

All features are in the target's frame and per direction, so a quarter turn of the scene only
permutes the direction axis (features.rotate_labels on axis -2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from treetamp.heuristics.approach import N_APPROACH, approach_features
from treetamp.streams import grasps as G
from treetamp.streams import ring as RG                                       # the stream's ring
from treetamp.world import robot as R
from treetamp.world.collision import MARGIN
from treetamp.world.geometry import rects_overlap
from treetamp.world.types import DIRECTIONS, Direction

N_RADII, N_ANGLES, N_YAWS = 8, 24, 3
N_GRID = N_RADII * N_ANGLES * N_YAWS
RADIUS_BANDS = (0.45, 0.6, 0.75)          # m: shoulder-to-tool horizontal distance bands
N_RING = 20                                # ring features per direction (reach_features)
N_REACH = N_RING + N_APPROACH              # what target_reach_features gives per direction
# The simulator's base check keeps MARGIN from everything: without it, the poses that hug a
# table (the best ones) were "free" here and hit the table there.
FOOT_HALF = R.BASE_SIZE[0] / 2 + MARGIN
CORRIDOR = 0.05                            # m: half width of the forearm's corridor
HAND_LENGTH = 0.15                         # m before the tool point left to the hand (sample-grasp)
TALL = 0.10                                # m above the tool point: surely in the arm's way


@dataclass(frozen=True)
class Surroundings:
    """A target's surroundings in its own frame, as rectangles (rows cx, cy, half x, half y, yaw)."""

    floor: np.ndarray          # (M, 5) tables first, then floor obstacles: what the base can hit
    n_tables: int
    clutter: np.ndarray        # (K, 5) other boxes and obstacles standing on tables
    clutter_top: np.ndarray    # (K,) their top heights above the floor


def surroundings(spec, obj: str) -> Surroundings:
    """What reach_features needs of a scene, around box `obj` at its initial pose."""
    box = spec.box(obj)
    others = [b for b in spec.boxes if b.name != obj] + [o for o in spec.obstacles if o.on != "floor"]
    clutter = np.array([(o.pose[0], o.pose[1], o.size[0] / 2, o.size[1] / 2, o.pose[2]) for o in others],
                       dtype=np.float64).reshape(-1, 5)
    top = np.array([spec.bottom(o) + o.size[2] for o in others], dtype=np.float64)
    return Surroundings(rects_in_frame(floor_rects(spec), box.pose), len(spec.tables),
                        rects_in_frame(clutter, box.pose), top)


def floor_rects(spec) -> np.ndarray:
    """(M, 5) rows (cx, cy, half x, half y, yaw) in the world for everything standing on the
    floor that the base can hit: the tables and the obstacles placed on the floor."""
    rows = [(t.center[0], t.center[1], t.size[0] / 2, t.size[1] / 2, 0.0) for t in spec.tables]
    rows += [(o.pose[0], o.pose[1], o.size[0] / 2, o.size[1] / 2, o.pose[2])
             for o in spec.obstacles if o.on == "floor"]
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


def rects_in_frame(rects: np.ndarray, pose) -> np.ndarray:
    """Rectangles (M, 5) moved into the frame of a pose (x, y, yaw)."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = rects[:, 0] - x, rects[:, 1] - y
    out = rects.copy()
    out[:, 0], out[:, 1] = c * dx + s * dy, -s * dx + c * dy
    out[:, 4] = rects[:, 4] - yaw
    return out


def overlaps(bases: np.ndarray, rects: np.ndarray, half: float = FOOT_HALF) -> np.ndarray:
    """(N,) whether a square footprint of half side `half` at each base (x, y, yaw) overlaps any
    rectangle, touching included (geometry.rects_overlap on every pair)."""
    if len(rects) == 0 or len(bases) == 0:
        return np.zeros(len(bases), dtype=bool)
    bx, by, byaw = (bases[:, i][:, None] for i in range(3))         # (N, 1)
    rx, ry, hx, hy, ryaw = (rects[:, i][None, :] for i in range(5))  # (1, M)
    return rects_overlap(rx - bx, ry - by, byaw, half, half, ryaw, hx, hy).any(axis=1)


def overlaps_near(bases: np.ndarray, rects: np.ndarray, half: float = FOOT_HALF) -> np.ndarray:
    """`overlaps`, the same test (geometry.rects_overlap) run only for the pairs whose
    centres are closer than both circumradii + 5 cm: the others are apart by far more than
    rounding. With one or two rectangles (a table) the reference's broadcasting is faster."""
    if len(rects) <= 2:
        return overlaps(bases, rects, half)
    out = np.zeros(len(bases), dtype=bool)
    if len(bases) == 0:
        return out
    reach_ = half * math.sqrt(2) + np.hypot(rects[:, 2], rects[:, 3]) + 0.05
    i, j = np.nonzero(np.hypot(rects[None, :, 0] - bases[:, :1], rects[None, :, 1] - bases[:, 1:2]) <= reach_)
    if len(i) == 0:
        return out
    hit = rects_overlap(rects[j, 0] - bases[i, 0], rects[j, 1] - bases[i, 1], bases[i, 2], half, half,
                        rects[j, 4], rects[j, 2], rects[j, 3])
    out[i[hit]] = True
    return out


def ring_candidates(tcp: np.ndarray, bottom: float, d: Direction):
    """Base poses (N, 3) in the target frame on a regular grid of the ring, with their shoulder
    radius (N,) and angle off the face normal (N,); None when no base height reaches the tool."""
    ring = RG.ring(bottom + tcp[2] - R.SHOULDER_Z, None if d is Direction.PZ else d.normal)
    if ring is None:
        return None
    r_min, r_max, centre, spread = ring
    r = r_min + (np.arange(N_RADII) + 0.5) / N_RADII * (r_max - r_min)
    off = (2 * (np.arange(N_ANGLES) + 0.5) / N_ANGLES - 1) * spread
    dyaw = (2 * (np.arange(N_YAWS) + 0.5) / N_YAWS - 1) * RG.YAW_SPREAD
    rr, oo, yy = (a.reshape(-1) for a in np.meshgrid(r, off, dyaw, indexing="ij"))
    th = centre + oo
    sx, sy = tcp[0] + rr * np.cos(th), tcp[1] + rr * np.sin(th)
    yaw = th + math.pi + yy
    x, y = RG.base_of(sx, sy, yaw, np)
    return np.stack([x, y, yaw], axis=1), rr, np.abs(oo), np.stack([sx, sy], axis=1)


def over_length(a: np.ndarray, b: np.ndarray, rects: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """(N,) summed length of the segments a[i] -> b[i] (2-D; b may be one point) inside the
    rectangles grown by `grow`: how far the arm reaches over a table from the shoulder to the
    tool (the slab clip of each rectangle, all pairs at once)."""
    b = np.broadcast_to(np.asarray(b, dtype=np.float64), a.shape)
    if len(rects) == 0 or len(a) == 0:
        return np.zeros(len(a))
    cx, cy, hx, hy, yaw = (rects[:, i][None, :] for i in range(5))       # (1, M)
    c, s = np.cos(yaw), np.sin(yaw)
    ax, ay, bx, by = (v[:, None] for v in (a[:, 0], a[:, 1], b[:, 0], b[:, 1]))
    p0 = (c * (ax - cx) + s * (ay - cy), -s * (ax - cx) + c * (ay - cy))  # (N, M) each
    p1 = (c * (bx - cx) + s * (by - cy), -s * (bx - cx) + c * (by - cy))
    return slab_clip(p0, p1, hx + grow, hy + grow).sum(axis=1)


def slab_clip(p0, p1, hx, hy) -> np.ndarray:
    """Length of each segment p0 -> p1 (in a rectangle's frame, coordinate pairs of arrays)
    inside the rectangle of half extents hx, hy (Liang-Barsky slabs, elementwise)."""
    lo, hi = np.zeros(p0[0].shape), np.ones(p0[0].shape)
    for k, h in ((0, hx), (1, hy)):
        dk = p1[k] - p0[k]
        flat = np.abs(dk) < 1e-12
        safe = np.where(flat, 1.0, dk)
        t0, t1 = (-h - p0[k]) / safe, (h - p0[k]) / safe
        inside = np.abs(p0[k]) <= h
        lo = np.maximum(lo, np.where(flat, np.where(inside, 0.0, 1.0), np.minimum(t0, t1)))
        hi = np.minimum(hi, np.where(flat, np.where(inside, 1.0, 0.0), np.maximum(t0, t1)))
    seg = np.hypot(p1[0] - p0[0], p1[1] - p0[1])
    return np.maximum(hi - lo, 0.0) * seg


def reach_features(size, bottom: float, env: Surroundings) -> np.ndarray:
    """(5, N_RING) per direction, for a box of `size` whose bottom is at `bottom`.

    Columns: 0 the ring exists; 1 fraction of the ring free; 2-5 fraction free in each radius
    band (below 0.45 m, 0.45-0.6, 0.6-0.75, beyond); 6 smallest free radius; 7 smallest angle
    off the normal among free poses; 8 fraction free within 35 deg of the normal (for +z,
    which has no normal: 0 and the fraction free); 9 the tool
    height above the floor; 10 the ring's outer radius; 11 the free fraction of the best of
    the ring's angle slices (the widest opening); 12 the shortest reach over a table from a
    free pose (shoulder to tool, m); 13, 14 the fraction of free poses reaching less than
    0.2 / 0.35 m over a table; 15 the shortest such reach within 35 deg of the normal (the
    arm's links hit the table edge most often when they reach far over it); 16 the fraction
    of free poses whose forearm corridor (shoulder to HAND_LENGTH before the tool, CORRIDOR
    each side) meets no clutter rising above the tool point, 17 the same and reaching less
    than 0.35 m over a table, 18 the fraction meeting no clutter TALL above the tool point,
    19 the shortest reach over a table from a pose with a clear corridor."""
    rects_t, n_tables = env.floor, env.n_tables
    out = np.zeros((len(DIRECTIONS), N_RING), dtype=np.float32)
    for di, d in enumerate(DIRECTIONS):
        tcp = tool_point(d, size)
        if tcp is None:
            continue
        out[di, 9] = bottom + tcp[2]
        ring = ring_candidates(tcp, bottom, d)
        if ring is None:
            out[di, 6], out[di, 7], out[di, 12], out[di, 15], out[di, 19] = 1.5, math.pi, 1.5, 1.5, 1.5
            continue
        bases, rr, off, shoulders = ring
        free = ~overlaps(bases, rects_t)
        out[di, 0] = 1.0
        out[di, 1] = free.mean()
        bands = np.digitize(rr, RADIUS_BANDS)
        for k in range(4):
            m = bands == k
            out[di, 2 + k] = free[m].mean() if m.any() else 0.0
        out[di, 6] = rr[free].min() if free.any() else 1.5
        if d is Direction.PZ:             # no face normal: keep the features turn-invariant
            out[di, 7], out[di, 8] = 0.0, out[di, 1]
        else:
            out[di, 7] = off[free].min() if free.any() else math.pi
            out[di, 8] = free[off < math.radians(35)].mean()
        out[di, 10] = rr.max()
        out[di, 11] = free.reshape(N_RADII, N_ANGLES, N_YAWS).mean(axis=(0, 2)).max()
        # The shoulder depends on (radius, angle) only, not on the base's yaw: reach over the
        # tables and the corridors once per shoulder, then spread over the yaws.
        sh = shoulders[::N_YAWS]
        over_all = np.repeat(over_length(sh, tcp[:2], rects_t[:n_tables]), N_YAWS)
        line = tcp[:2] - sh
        end = tcp[:2] - line * np.minimum(1.0, HAND_LENGTH / np.linalg.norm(line, axis=1))[:, None]
        h = bottom + tcp[2]
        low_all = np.repeat(over_length(sh, end, env.clutter[env.clutter_top > h - 0.02], CORRIDOR) == 0, N_YAWS)
        tall_all = np.repeat(over_length(sh, end, env.clutter[env.clutter_top > h + TALL], CORRIDOR) == 0, N_YAWS)
        over, low, tall = over_all[free], low_all[free], tall_all[free]
        narrow = off[free] < math.radians(35) if d is not Direction.PZ else np.ones(len(over), bool)
        any_free = len(over) > 0
        out[di, 12] = over.min() if any_free else 1.5
        out[di, 13] = (over < 0.2).mean() if any_free else 0.0
        out[di, 14] = (over < 0.35).mean() if any_free else 0.0
        out[di, 15] = over[narrow].min() if narrow.any() else 1.5
        out[di, 16] = low.mean() if any_free else 0.0
        out[di, 17] = (low & (over < 0.35)).mean() if any_free else 0.0
        out[di, 18] = tall.mean() if any_free else 0.0
        out[di, 19] = over[low].min() if low.any() else 1.5
    return out


def target_reach_features(spec, obj: str) -> np.ndarray:
    """(5, N_REACH): reach_features then approach_features of box `obj` at its initial pose."""
    box = spec.box(obj)
    env = surroundings(spec, obj)
    bottom = spec.bottom(box)
    return np.concatenate([reach_features(box.size, bottom, env), approach_features(box.size, bottom, env)], axis=1)


# ---------------------------------------------------------------- one candidate base at a time
N_CANDIDATE = 17
N_BASE_IN = N_CANDIDATE + N_APPROACH       # the base network's inputs (nn.base_inputs), before the top flag


def grasp_yaw(d: Direction, size) -> float:
    """Yaw in the target frame of what fixes the arm's wrist: the approach for a side grasp,
    the finger axis for a top grasp (sample-grasp's first choice, grasps.make_grasp)."""
    if d is Direction.PZ:
        axes = G.finger_axes(d, size)
        return 0.0 if not axes or axes[0][0] == 0 else math.pi / 2
    n = d.normal
    return math.atan2(-n[1], -n[0])


def candidate_features(bases: np.ndarray, tcp: np.ndarray, bottom: float, d: Direction,
                       env: Surroundings, yaw_g: float = 0.0) -> np.ndarray:
    """(N, N_CANDIDATE) exact geometry of candidate bases (x, y, yaw in the target frame) for
    the grasp whose tool point is `tcp` (target frame, z from the box's bottom).

    Columns: 0 footprint free; 1 shoulder-to-tool horizontal distance; 2 height of the tool
    over the shoulder; 3 3-D distance; 4 |angle| of the shoulder off the face normal (0 for
    +z); 5, 6 cos and sin of the tool's bearing seen from the base's heading; 7 reach over a
    table; 8 forearm corridor free of clutter above the tool; 9 free of clutter TALL above it;
    10 tool height above the floor; 11 the box's bottom height; 12 the ring's outer radius;
    13-16 cos, sin, cos 2x, sin 2x of the grasp's yaw `yaw_g` (grasp_yaw) seen from the base's
    heading: which way the wrist must turn (the 2x pair is what a top grasp's symmetric
    fingers care about). All relative to the target and the direction: invariant under a turn of the scene."""
    bases = np.asarray(bases, dtype=np.float64).reshape(-1, 3)
    bx, by, yaw = bases[:, 0], bases[:, 1], bases[:, 2]
    sx, sy = RG.shoulder_of(bx, by, yaw, np)
    sh = np.stack([sx, sy], axis=1)
    vx, vy = sx - tcp[0], sy - tcp[1]
    hd = np.hypot(vx, vy)
    h = bottom + tcp[2]
    dz = h - R.SHOULDER_Z
    if d is Direction.PZ:
        off = np.zeros(len(bases))
    else:
        n = d.normal
        off = np.abs(np.arctan2(n[0] * vy - n[1] * vx, n[0] * vx + n[1] * vy))
    bearing = np.arctan2(-vy, -vx) - yaw
    line = tcp[:2] - sh
    end = tcp[:2] - line * np.minimum(1.0, HAND_LENGTH / np.maximum(np.linalg.norm(line, axis=1), 1e-9))[:, None]
    out = np.zeros((len(bases), N_CANDIDATE), dtype=np.float32)
    out[:, 0] = ~overlaps(bases, env.floor)
    out[:, 1], out[:, 2], out[:, 3], out[:, 4] = hd, dz, np.hypot(hd, dz), off
    out[:, 5], out[:, 6] = np.cos(bearing), np.sin(bearing)
    out[:, 7] = over_length(sh, tcp[:2], env.floor[:env.n_tables])
    out[:, 8] = over_length(sh, end, env.clutter[env.clutter_top > h - 0.02], CORRIDOR) == 0
    out[:, 9] = over_length(sh, end, env.clutter[env.clutter_top > h + TALL], CORRIDOR) == 0
    out[:, 10], out[:, 11] = h, bottom
    out[:, 12] = RG.outer_radius(dz)
    rel = yaw_g - yaw
    out[:, 13], out[:, 14], out[:, 15], out[:, 16] = np.cos(rel), np.sin(rel), np.cos(2 * rel), np.sin(2 * rel)
    return out


N_SUMMARY = 6
SUMMARY_TOP = (3, 10)


def summarise(p: np.ndarray) -> np.ndarray:
    """(..., N_SUMMARY) of the base network's probabilities over a ring grid (..., N_GRID), 0
    where the footprint is not free: the best, the mean of the best 3 and 10, the fractions
    above 0.5 and 0.2, and -sum log(1 - p) / 10 (how many bases look good, softly). A
    direction is feasible when some base is, so these are what the head needs of the grid."""
    s = np.sort(p, axis=-1)
    return np.stack([s[..., -1], s[..., -SUMMARY_TOP[0]:].mean(-1), s[..., -SUMMARY_TOP[1]:].mean(-1),
                     (p > 0.5).mean(-1), (p > 0.2).mean(-1),
                     -np.log1p(-np.minimum(p, 0.999)).sum(-1) / 10], axis=-1).astype(np.float32)


def tool_point(d: Direction, size) -> np.ndarray | None:
    """The tool point of sample-grasp's grasp from direction d on a box of `size`, in the
    target frame with z measured from the box's bottom; None when the box has no such grasp."""
    g = G.make_grasp("t", d, size)
    if g is None:
        return None
    tcp = np.array(g.pose[0], dtype=np.float64)
    tcp[2] += size[2] / 2
    return tcp


def grid_poses(spec, obj: str, d: Direction) -> np.ndarray | None:
    """(N_GRID, 3) the base poses (target frame) of ring_grid's rows for box obj and
    direction d; None when the direction has no grasp or no ring."""
    box = spec.box(obj)
    tcp = tool_point(d, box.size)
    ring = None if tcp is None else ring_candidates(tcp, spec.bottom(box), d)
    return None if ring is None else ring[0]


def ring_grid(spec, obj: str) -> np.ndarray:
    """(5, N_GRID, N_CANDIDATE) candidate_features of the fixed grid of each direction's ring
    (grid_poses) for box `obj` at its initial pose; all zeros (footprint not free) where the
    direction has no grasp or no ring. What the base network scores to summarise a direction
    (nn.Models.summary)."""
    box = spec.box(obj)
    env = surroundings(spec, obj)
    bottom = spec.bottom(box)
    out = np.zeros((len(DIRECTIONS), N_GRID, N_CANDIDATE), dtype=np.float32)
    for di, d in enumerate(DIRECTIONS):
        poses = grid_poses(spec, obj, d)
        if poses is not None:
            out[di] = candidate_features(poses, tool_point(d, box.size), bottom, d, env, grasp_yaw(d, box.size))
    return out


def candidates_of_samples(base_features: np.ndarray, base_direction: np.ndarray, base_target: np.ndarray,
                          spec, targets) -> np.ndarray:
    """candidate_features of labelled base samples (labels.py rows: the stored base pose and
    tool point in the target frame, features.base_features columns 0-3 and 14-16)."""
    out = np.zeros((len(base_features), N_CANDIDATE), dtype=np.float32)
    envs: dict[int, tuple[Surroundings, float, tuple]] = {}
    for t in np.unique(base_target):
        obj = str(targets[t])
        box = spec.box(obj)
        envs[int(t)] = (surroundings(spec, obj), spec.bottom(box), box.size)
    for (t, di), rows in _groups(base_target, base_direction).items():
        env, bottom, size = envs[t]
        bf = base_features[rows]
        bases = np.stack([bf[:, 0], bf[:, 1], np.arctan2(bf[:, 3], bf[:, 2])], axis=1)
        d = DIRECTIONS[di]
        out[rows] = candidate_features(bases, bf[0, 14:17].astype(np.float64), bottom, d, env, grasp_yaw(d, size))
    return out


def _groups(a: np.ndarray, b: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    keys: dict[tuple[int, int], list[int]] = {}
    for i, k in enumerate(zip(a.tolist(), b.tolist())):
        keys.setdefault((int(k[0]), int(k[1])), []).append(i)
    return {k: np.array(v) for k, v in keys.items()}
