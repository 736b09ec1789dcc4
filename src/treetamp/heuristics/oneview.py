"""The geometry of a target's first view in one pass: reach.target_reach_features and
reach.ring_grid, all five directions at once.

The planner needs both for the first decision about each target (policy.LearnedPolicy.view)
and the reference functions cost ~10 ms together: each calls `surroundings`, the grasp
geometry and `ring_candidates` again, and they run ~60 small NumPy calls per direction
(overlaps, over_length, the approach line's point tests) whose cost is their overhead, not
their arithmetic. Here every such test runs once over the rows of all directions.

Exactness. Training and the labelled shards use the reference functions, so these must give
the same numbers, not nearly the same: every value is computed by the same element-wise
operations on the same inputs (one row's result does not depend on its neighbours), the
sums that feed thresholds are replaced by tests on their terms only where the terms are
non-negative (a sum of such terms is 0 exactly when each is), and every per-direction
reduction is the reference's own on the same subset. The reference stays the definition;
tests/test_heuristics_oneview.py compares the two bit for bit on generated scenes.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from treetamp.heuristics import reach as RC
from treetamp.heuristics.approach import APPROACH_HEIGHTS, APPROACH_NONE, APPROACH_STEPS, APPROACH_WIDTHS, N_APPROACH
from treetamp.streams import grasps as G
from treetamp.streams.pick import REACH, RING_MIN, SIDE_SPREAD, YAW_SPREAD
from treetamp.world import robot as R
from treetamp.world.types import DIRECTIONS, Direction


@functools.lru_cache(maxsize=256)
def grasp_geometry(size: tuple[float, float, float]) -> tuple:
    """Per direction (reach.tool_point or None, reach.grasp_yaw, the grasp pose's own z):
    pure functions of the box size, so cached (make_grasp is ~0.1 ms a call). The arrays
    are read-only: they are shared."""
    out = []
    for d in DIRECTIONS:
        g = G.make_grasp("t", d, size)
        tcp, z = None, 0.0
        if g is not None:                      # reach.tool_point, keeping the pose's z for approach.py
            tcp = np.array(g.pose[0], dtype=np.float64)
            z = float(tcp[2])
            tcp[2] += size[2] / 2
            tcp.setflags(write=False)
        out.append((tcp, RC.grasp_yaw(d, size), z))
    return tuple(out)


def _terms(a: np.ndarray, b: np.ndarray, rects: np.ndarray, grow: float) -> np.ndarray:
    """(N, M) the per-rectangle terms of reach.over_length (b per row). A segment whose
    bounding box stays farther than the rectangle's circumradius (+1 um) from its centre
    cannot meet it: its term is 0.0 there too (hi <= lo by far more than rounding), so only
    the other pairs are computed, with the same operations on the same numbers."""
    out = np.zeros((len(a), len(rects)))
    cx, cy, hx, hy, yaw = (rects[:, i] for i in range(5))
    c, s = np.cos(yaw), np.sin(yaw)
    rad = np.hypot(hx + grow, hy + grow) + 1e-6
    lx, hx_, ly, hy_ = (f(a[:, k], b[:, k])[:, None] for k in (0, 1) for f in (np.minimum, np.maximum))
    i, j = np.nonzero((lx - rad <= cx) & (cx <= hx_ + rad) & (ly - rad <= cy) & (cy <= hy_ + rad))
    if len(i) == 0:
        return out
    c, s, cx, cy, hx, hy = c[j], s[j], cx[j], cy[j], hx[j], hy[j]
    ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
    p0 = (c * (ax - cx) + s * (ay - cy), -s * (ax - cx) + c * (ay - cy))
    p1 = (c * (bx - cx) + s * (by - cy), -s * (bx - cx) + c * (by - cy))
    lo, hi = np.zeros(p0[0].shape), np.ones(p0[0].shape)
    for k, h in ((0, hx + grow), (1, hy + grow)):
        dk = p1[k] - p0[k]
        flat = np.abs(dk) < 1e-12
        safe = np.where(flat, 1.0, dk)
        t0, t1 = (-h - p0[k]) / safe, (h - p0[k]) / safe
        inside = np.abs(p0[k]) <= h
        lo = np.maximum(lo, np.where(flat, np.where(inside, 0.0, 1.0), np.minimum(t0, t1)))
        hi = np.minimum(hi, np.where(flat, np.where(inside, 1.0, 0.0), np.maximum(t0, t1)))
    seg = np.hypot(p1[0] - p0[0], p1[1] - p0[1])
    out[i, j] = np.maximum(hi - lo, 0.0) * seg
    return out


def _over(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """reach.over_length with b per row; the sum over the same rectangles in the same order."""
    if len(rects) == 0 or len(a) == 0:
        return np.zeros(len(a))
    return _terms(a, b, rects, 0.0).sum(axis=1)


def _corridors(a: np.ndarray, b: np.ndarray, env: RC.Surroundings, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) twice: reach.over_length(a, b, clutter rising above h[row] - 0.02, resp. h[row] +
    TALL, CORRIDOR) == 0, the tool height h per row. The terms are >= 0, so a sum is 0 exactly
    when every term it counts is: one table of terms serves both tests and every row, over
    the clutter that is counted anywhere."""
    keep = env.clutter_top > h.min() - 0.02 if len(h) else np.zeros(0, bool)
    clutter, top = env.clutter[keep], env.clutter_top[keep]
    if len(clutter) == 0:
        return np.ones(len(a), dtype=bool), np.ones(len(a), dtype=bool)
    hit = _terms(a, b, clutter, RC.CORRIDOR) != 0
    low = ~(hit & (top[None, :] > (h - 0.02)[:, None])).any(axis=1)
    tall = ~(hit & (top[None, :] > (h + RC.TALL)[:, None])).any(axis=1)
    return low, tall


def _inside(pts: np.ndarray, rects: np.ndarray, grow: float) -> np.ndarray:
    """(N, M) approach._inside before its any(): the point-in-rectangle table."""
    cx, cy, hx, hy, yaw = (rects[:, i][None, :] for i in range(5))
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = pts[:, :1] - cx, pts[:, 1:2] - cy
    return (np.abs(c * dx + s * dy) <= hx + grow) & (np.abs(-s * dx + c * dy) <= hy + grow)


def _first(hit: np.ndarray) -> np.ndarray:
    """approach._first along the last axis (the steps)."""
    return np.where(hit.any(axis=-1), APPROACH_STEPS[np.argmax(hit, axis=-1)], APPROACH_NONE)


def approach_features(size, bottom: float, env: RC.Surroundings) -> np.ndarray:
    """approach.approach_features, the four side lines' points tested together."""
    out = np.zeros((len(DIRECTIONS), N_APPROACH), dtype=np.float32)
    geo = grasp_geometry(tuple(size))
    side = [di for di, d in enumerate(DIRECTIONS) if d is not Direction.PZ and geo[di][0] is not None]
    if not side:
        return out
    ns = len(APPROACH_STEPS)
    pts = np.concatenate([geo[di][0][None, :2] + APPROACH_STEPS[:, None]
                          * np.asarray(DIRECTIONS[di].normal[:2], dtype=np.float64)[None] for di in side])
    h = np.array([bottom + geo[di][2] + size[2] / 2 for di in side])     # approach.py's own sum

    def table(rects, grow):
        return _inside(pts, rects, grow).reshape(len(side), ns, -1) if len(rects) else None

    tables = table(env.floor[:env.n_tables], 0.0)
    floors = table(env.floor[env.n_tables:], 0.05)
    col = out[side]
    col[:, 0] = _first(~tables.any(axis=2)) if tables is not None else APPROACH_STEPS[0]
    col[:, 9] = _first(floors.any(axis=2)) if floors is not None else APPROACH_NONE
    k = 1
    for dz in APPROACH_HEIGHTS:
        for w in APPROACH_WIDTHS:
            if len(env.clutter):
                rising = env.clutter_top[None, None, :] > (h + dz)[:, None, None]
                col[:, k] = _first((table(env.clutter, w) & rising).any(axis=2))
            else:
                col[:, k] = APPROACH_NONE
            k += 1
    out[side] = col
    return out


# ring_candidates' grid steps: the same expressions, so the same numbers
_U_R = (np.arange(RC.N_RADII) + 0.5) / RC.N_RADII
_U_A = 2 * (np.arange(RC.N_ANGLES) + 0.5) / RC.N_ANGLES - 1
_DYAW = (2 * (np.arange(RC.N_YAWS) + 0.5) / RC.N_YAWS - 1) * YAW_SPREAD


def _rings(geo, bottom: float) -> dict[int, tuple]:
    """reach.ring_candidates of every direction that has one, {di: (bases, rr, |off|,
    shoulders)}: the per-direction scalars as there, the element-wise work on all rows."""
    dirs, r_, o_, c_ = [], [], [], []
    for di, d in enumerate(DIRECTIONS):
        tcp = geo[di][0]
        if tcp is None:
            continue
        dz = bottom + tcp[2] - R.SHOULDER_Z
        if abs(dz) >= REACH:
            continue
        r_max = math.sqrt(REACH ** 2 - dz ** 2)
        if r_max <= RING_MIN:
            continue
        if d is Direction.PZ:
            centre, spread = 0.0, math.pi
        else:
            n = d.normal
            centre, spread = math.atan2(n[1], n[0]), SIDE_SPREAD
        dirs.append(di)
        r_.append(RING_MIN + _U_R * (r_max - RING_MIN))
        o_.append(_U_A * spread)
        c_.append(centre)
    if not dirs:
        return {}
    ny, na = RC.N_YAWS, RC.N_ANGLES
    rr = np.repeat(np.concatenate(r_), na * ny)                                # meshgrid(r, off, dyaw, ij)
    oo = np.concatenate([np.tile(np.repeat(o, ny), RC.N_RADII) for o in o_])
    yy = np.tile(_DYAW, len(dirs) * RC.N_RADII * na)
    th = _rows(c_) + oo
    tcp = np.concatenate([np.broadcast_to(geo[di][0], (RC.N_GRID, 3)) for di in dirs])
    sx, sy = tcp[:, 0] + rr * np.cos(th), tcp[:, 1] + rr * np.sin(th)
    yaw = th + math.pi + yy
    mx, my = R.MOUNT_XY
    x = sx - (np.cos(yaw) * mx - np.sin(yaw) * my)
    y = sy - (np.sin(yaw) * mx + np.cos(yaw) * my)
    bases, sh, aoff = np.stack([x, y, yaw], axis=1), np.stack([sx, sy], axis=1), np.abs(oo)
    ng = RC.N_GRID
    return {di: (bases[i * ng:(i + 1) * ng], rr[i * ng:(i + 1) * ng], aoff[i * ng:(i + 1) * ng],
                 sh[i * ng:(i + 1) * ng]) for i, di in enumerate(dirs)}


def _overlaps(bases: np.ndarray, rects: np.ndarray, half: float = RC.FOOT_HALF) -> np.ndarray:
    """reach.overlaps, the separating-axis test run only for the pairs whose centres are
    closer than both circumradii + 5 cm: the others are apart by far more than rounding."""
    out = np.zeros(len(bases), dtype=bool)
    if len(rects) == 0 or len(bases) == 0:
        return out
    reach_ = half * math.sqrt(2) + np.hypot(rects[:, 2], rects[:, 3]) + 0.05
    i, j = np.nonzero(np.hypot(rects[None, :, 0] - bases[:, :1], rects[None, :, 1] - bases[:, 1:2]) <= reach_)
    if len(i) == 0:
        return out
    bx, by, byaw = (bases[i, k] for k in range(3))
    rx, ry, hx, hy, ryaw = (rects[j, k] for k in range(5))
    dx, dy = rx - bx, ry - by
    sep = np.zeros(dx.shape, dtype=bool)
    for yaw in (byaw, ryaw):
        for k in range(2):
            a = yaw + k * math.pi / 2
            ax, ay = np.cos(a), np.sin(a)
            rb = half * (np.abs(np.cos(byaw - a)) + np.abs(np.sin(byaw - a)))
            rr = hx * np.abs(np.cos(ryaw - a)) + hy * np.abs(np.sin(ryaw - a))
            sep |= np.abs(dx * ax + dy * ay) > rb + rr
    out[i[~sep]] = True
    return out


def _rows(per_direction, n: int = RC.N_GRID) -> np.ndarray:
    return np.repeat(np.asarray(per_direction, dtype=np.float64), n)


def view_geometry(spec, obj: str, env: RC.Surroundings | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(reach.target_reach_features(spec, obj), reach.ring_grid(spec, obj)), equal to them."""
    box = spec.box(obj)
    env = env if env is not None else RC.surroundings(spec, obj)
    bottom = spec.bottom(box)
    size = tuple(box.size)
    geo = grasp_geometry(size)
    grid = np.zeros((len(DIRECTIONS), RC.N_GRID, RC.N_CANDIDATE), dtype=np.float32)
    rings = _rings(geo, bottom)
    dirs = list(rings)
    free_of: dict[int, np.ndarray] = {}
    corridors: dict[int, tuple] = {}
    if dirs:
        ng = RC.N_GRID
        bases = np.concatenate([rings[di][0] for di in dirs])
        tcp = np.concatenate([np.broadcast_to(geo[di][0], (ng, 3)) for di in dirs])
        h = [bottom + geo[di][0][2] for di in dirs]
        dz = [hd - R.SHOULDER_Z for hd in h]
        bx, by, yaw = bases[:, 0], bases[:, 1], bases[:, 2]
        mx, my = R.MOUNT_XY
        sx, sy = bx + np.cos(yaw) * mx - np.sin(yaw) * my, by + np.sin(yaw) * mx + np.cos(yaw) * my
        sh = np.stack([sx, sy], axis=1)
        vx, vy = sx - tcp[:, 0], sy - tcp[:, 1]
        hd = np.hypot(vx, vy)
        n0 = _rows([DIRECTIONS[di].normal[0] for di in dirs])
        n1 = _rows([DIRECTIONS[di].normal[1] for di in dirs])
        off = np.abs(np.arctan2(n0 * vy - n1 * vx, n0 * vx + n1 * vy))
        off[np.repeat([DIRECTIONS[di] is Direction.PZ for di in dirs], ng)] = 0.0
        bearing = np.arctan2(-vy, -vx) - yaw
        line = tcp[:, :2] - sh
        end = tcp[:, :2] - line * np.minimum(1.0, RC.HAND_LENGTH / np.maximum(np.linalg.norm(line, axis=1),
                                                                               1e-9))[:, None]
        hr, dzr = _rows(h), _rows(dz)
        free = ~_overlaps(bases, env.floor)
        out = np.zeros((len(bases), RC.N_CANDIDATE), dtype=np.float32)
        out[:, 0] = free
        out[:, 1], out[:, 2], out[:, 3], out[:, 4] = hd, dzr, np.hypot(hd, dzr), off
        out[:, 5], out[:, 6] = np.cos(bearing), np.sin(bearing)
        out[:, 7] = _over(sh, tcp[:, :2], env.floor[:env.n_tables])
        out[:, 8], out[:, 9] = _corridors(sh, end, env, hr)
        out[:, 10], out[:, 11] = hr, bottom
        out[:, 12] = _rows([math.sqrt(max(REACH ** 2 - z ** 2, 0.0)) for z in dz])
        rel = _rows([geo[di][1] for di in dirs]) - yaw
        out[:, 13], out[:, 14], out[:, 15], out[:, 16] = np.cos(rel), np.sin(rel), np.cos(2 * rel), np.sin(2 * rel)
        grid[dirs] = out.reshape(len(dirs), ng, RC.N_CANDIDATE)
        free_of = {di: free[i * ng:(i + 1) * ng] for i, di in enumerate(dirs)}
        corridors = _ring_corridors(rings, dirs, geo, h, env)
    reach = np.concatenate([_reach_rows(size, bottom, geo, rings, free_of, corridors),
                            approach_features(size, bottom, env)], axis=1)
    return reach, grid


def _ring_corridors(rings, dirs, geo, h, env) -> dict[int, tuple]:
    """Per direction, reach_features' reach over the tables and its two corridor tests, for
    the ring's shoulders (one per radius and angle, from ring_candidates itself)."""
    ny = RC.N_YAWS
    sh = np.concatenate([rings[di][3][::ny] for di in dirs])
    tcp = np.concatenate([np.broadcast_to(geo[di][0][:2], (len(rings[di][3][::ny]), 2)) for di in dirs])
    line = tcp - sh
    end = tcp - line * np.minimum(1.0, RC.HAND_LENGTH / np.linalg.norm(line, axis=1))[:, None]
    per = RC.N_GRID // ny
    hr = np.repeat(np.asarray(h, dtype=np.float64), per)
    over = _over(sh, tcp, env.floor[:env.n_tables])
    low, tall = _corridors(sh, end, env, hr)
    return {di: tuple(np.repeat(a[i * per:(i + 1) * per], ny) for a in (over, low, tall))
            for i, di in enumerate(dirs)}


def _reach_rows(size, bottom, geo, rings, free_of, corridors) -> np.ndarray:
    """reach.reach_features from the shared pieces: the same reductions on the same subsets."""
    out = np.zeros((len(DIRECTIONS), RC.N_RING), dtype=np.float32)
    for di, d in enumerate(DIRECTIONS):
        tcp = geo[di][0]
        if tcp is None:
            continue
        out[di, 9] = bottom + tcp[2]
        if di not in rings:
            out[di, 6], out[di, 7], out[di, 12], out[di, 15], out[di, 19] = 1.5, math.pi, 1.5, 1.5, 1.5
            continue
        _, rr, off, _ = rings[di]
        free = free_of[di]
        out[di, 0] = 1.0
        out[di, 1] = free.mean()
        bands = np.digitize(rr, RC.RADIUS_BANDS)
        for k in range(4):
            m = bands == k
            out[di, 2 + k] = free[m].mean() if m.any() else 0.0
        out[di, 6] = rr[free].min() if free.any() else 1.5
        if d is Direction.PZ:
            out[di, 7], out[di, 8] = 0.0, out[di, 1]
        else:
            out[di, 7] = off[free].min() if free.any() else math.pi
            out[di, 8] = free[off < math.radians(35)].mean()
        out[di, 10] = rr.max()
        out[di, 11] = free.reshape(RC.N_RADII, RC.N_ANGLES, RC.N_YAWS).mean(axis=(0, 2)).max()
        over_all, low_all, tall_all = corridors[di]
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
