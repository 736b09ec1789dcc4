"""The geometry of a target's first view in one pass: reach.target_reach_features and
reach.ring_grid, all five directions at once.

The planner needs both for its first decision about each target (policy.LearnedPolicy.view)
and the reference functions cost ~10 ms together: each calls `surroundings`, make_grasp and
`ring_candidates` again, and they run ~60 small NumPy calls per direction (overlaps,
over_length, the approach line's point tests) whose cost is their overhead, not their
arithmetic. Here (~2.5 ms): every such test runs once over the rows of all directions; the
corridor tests (segment against clutter) only for pairs whose bounding boxes meet; the
grid's reach and corridors are copied from the ring's wherever the shoulder recomputed from
the base is the same to the bit; and with full=False only the poses whose footprint is free
get the grid's other columns (nothing reads the others).

Exactness. Training and the labelled shards use the reference functions, so these must give
the same numbers, not nearly the same: every value is computed by the same element-wise
operations on the same inputs (one row's result does not depend on its neighbours), a sum
that only feeds `== 0` becomes a test on its terms (they are >= 0), a mean of booleans is
their count over their number, and anything whose reference is already fast (overlaps,
over_length on the tables) is the reference itself. reach.py stays the definition;
tests/test_heuristics_oneview.py compares the two bit for bit on generated scenes.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from treetamp.heuristics import reach as RC
from treetamp.heuristics.approach import (APPROACH_HEIGHTS, APPROACH_NONE, APPROACH_STEPS, APPROACH_WIDTHS,
                                          FLOOR_COLUMN, N_APPROACH, clutter_column, inside_table)
from treetamp.streams import grasps as G
from treetamp.streams import ring as RG
from treetamp.world import robot as R
from treetamp.world.types import DIRECTIONS, Direction


def grasp_position(d: Direction, size) -> np.ndarray | None:
    """The position of grasps.make_grasp(_, d, size).pose, or None where it gives no grasp:
    make_grasp's own arithmetic without the rotation and quaternion it also builds (~0.1 ms
    a call, 5 per target). Tested equal to make_grasp (tests/test_heuristics_oneview.py)."""
    if not G.finger_axes(d, size):
        return None
    n = np.array(d.normal)
    half = np.array(size) / 2
    k = int(np.argmax(np.abs(n)))
    pos = n * (half[k] - min(G.DEPTH, half[k]))
    if d is not Direction.PZ:
        h = G.side_height(size)
        if h is None:
            return None
        pos[2] = h
    return np.array([float(v) for v in pos], dtype=np.float64)


@functools.lru_cache(maxsize=256)
def grasp_geometry(size: tuple[float, float, float]) -> tuple:
    """Per direction (reach.tool_point or None, reach.grasp_yaw, the grasp pose's own z):
    pure functions of the box size, cached. The arrays are read-only: they are shared."""
    out = []
    for d in DIRECTIONS:
        tcp = grasp_position(d, size)
        z = 0.0
        if tcp is not None:                    # reach.tool_point, keeping the pose's z for approach.py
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
    out[i, j] = RC.slab_clip(p0, p1, hx + grow, hy + grow)
    return out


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
        return inside_table(pts, rects, grow).reshape(len(side), ns, -1) if len(rects) else None

    tables = table(env.floor[:env.n_tables], 0.0)
    floors = table(env.floor[env.n_tables:], 0.05)
    col = out[side]
    col[:, 0] = _first(~tables.any(axis=2)) if tables is not None else APPROACH_STEPS[0]
    col[:, FLOOR_COLUMN] = _first(floors.any(axis=2)) if floors is not None else APPROACH_NONE
    near = {w: table(env.clutter, w) for w in APPROACH_WIDTHS}     # the heights only select rectangles
    for dz in APPROACH_HEIGHTS:
        rising = env.clutter_top[None, None, :] > (h + dz)[:, None, None]
        for w in APPROACH_WIDTHS:
            col[:, clutter_column(dz, w)] = (_first((near[w] & rising).any(axis=2)) if near[w] is not None
                                             else APPROACH_NONE)
    out[side] = col
    return out


# ring_candidates' grid steps: the same expressions, so the same numbers
_U_R = (np.arange(RC.N_RADII) + 0.5) / RC.N_RADII
_U_A = 2 * (np.arange(RC.N_ANGLES) + 0.5) / RC.N_ANGLES - 1
_DYAW = (2 * (np.arange(RC.N_YAWS) + 0.5) / RC.N_YAWS - 1) * RG.YAW_SPREAD


def _rings(geo, bottom: float) -> dict[int, tuple]:
    """reach.ring_candidates of every direction that has one, {di: (bases, rr, |off|,
    shoulders)}: the per-direction scalars as there, the element-wise work on all rows."""
    dirs, r_, o_, c_ = [], [], [], []
    for di, d in enumerate(DIRECTIONS):
        tcp = geo[di][0]
        if tcp is None:
            continue
        ring = RG.ring(bottom + tcp[2] - R.SHOULDER_Z, None if d is Direction.PZ else d.normal)
        if ring is None:
            continue
        r_min, r_max, centre, spread = ring
        dirs.append(di)
        r_.append(r_min + _U_R * (r_max - r_min))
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
    x, y = RG.base_of(sx, sy, yaw, np)
    bases, sh, aoff = np.stack([x, y, yaw], axis=1), np.stack([sx, sy], axis=1), np.abs(oo)
    ng = RC.N_GRID
    return {di: (bases[i * ng:(i + 1) * ng], rr[i * ng:(i + 1) * ng], aoff[i * ng:(i + 1) * ng],
                 sh[i * ng:(i + 1) * ng]) for i, di in enumerate(dirs)}


def _distinct(increasing: np.ndarray) -> np.ndarray:
    """The distinct values of an increasing array, without np.unique (whose first call
    imports numpy.ma: 20 ms)."""
    return increasing[np.diff(increasing, prepend=-1) != 0]


def _rows(per_direction, n: int = RC.N_GRID) -> np.ndarray:
    return np.repeat(np.asarray(per_direction, dtype=np.float64), n)


def view_geometry(spec, obj: str, env: RC.Surroundings | None = None,
                  full: bool = True, with_grid: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """(reach.target_reach_features(spec, obj), reach.ring_grid(spec, obj)), equal to them.
    full=False leaves the grid's rows of poses whose footprint is not free all zeros: the
    base network never scores them (nn.Models.grid_probs) and reach_features looks at the
    free poses only, so the policy skips about half of the work. with_grid=False: the reach
    features alone (None for the grid), as the base ranking of a placement asks for them."""
    box = spec.box(obj)
    env = env if env is not None else RC.surroundings(spec, obj)
    bottom = spec.bottom(box)
    size = tuple(box.size)
    geo = grasp_geometry(size)
    grid = np.zeros((len(DIRECTIONS), RC.N_GRID, RC.N_CANDIDATE), dtype=np.float32) if with_grid else None
    rings = _rings(geo, bottom)
    dirs = list(rings)
    free_of: dict[int, np.ndarray] = {}
    corridors: dict[int, np.ndarray] = {}
    if dirs:
        ng, ny = RC.N_GRID, RC.N_YAWS
        all_bases = np.concatenate([rings[di][0] for di in dirs])
        free_all = ~RC.overlaps_near(all_bases, env.floor)
        rows = np.arange(len(all_bases)) if full else np.nonzero(free_all)[0]
        # reach_features' reach and corridors, from ring_candidates' own shoulders (one per
        # radius and angle: row // N_YAWS); the reach features read these and the free poses.
        h = np.array([bottom + geo[di][0][2] for di in dirs])   # the reference's Python floats, exactly
        ring_sh = np.concatenate([rings[di][3] for di in dirs])
        ring = _ring_corridors(ring_sh[::ny], np.stack([geo[di][0][:2] for di in dirs]), h, env,
                               _distinct(rows // ny))
        if grid is not None:
            _fill_grid(grid, geo, bottom, dirs, all_bases, free_all, rows, h, ring, ring_sh, env)
        per = ng // ny
        for i, di in enumerate(dirs):
            free_of[di] = free_all[i * ng:(i + 1) * ng]
            corridors[di] = np.repeat(ring[:, i * per:(i + 1) * per], ny, axis=1)
    reach = np.concatenate([_reach_rows(size, bottom, geo, rings, free_of, corridors),
                            approach_features(size, bottom, env)], axis=1)
    return reach, grid


def _fill_grid(grid, geo, bottom, dirs, all_bases, free_all, rows, h, ring, ring_sh, env) -> None:
    """reach.ring_grid's rows `rows` of the directions `dirs`, into `grid`."""
    ng, ny = RC.N_GRID, RC.N_YAWS
    block = rows // ng                                      # each row's direction, as an index into dirs
    dz = np.array([bottom + geo[di][0][2] - R.SHOULDER_Z for di in dirs])
    tcp = np.stack([geo[di][0] for di in dirs])[block]
    bases = all_bases[rows]
    bx, by, yaw = bases[:, 0], bases[:, 1], bases[:, 2]
    sx, sy = RG.shoulder_of(bx, by, yaw, np)
    sh = np.stack([sx, sy], axis=1)
    vx, vy = sx - tcp[:, 0], sy - tcp[:, 1]
    hd = np.hypot(vx, vy)
    n0 = np.array([DIRECTIONS[di].normal[0] for di in dirs])[block]
    n1 = np.array([DIRECTIONS[di].normal[1] for di in dirs])[block]
    off = np.abs(np.arctan2(n0 * vy - n1 * vx, n0 * vx + n1 * vy))
    off[np.array([DIRECTIONS[di] is Direction.PZ for di in dirs])[block]] = 0.0
    bearing = np.arctan2(-vy, -vx) - yaw
    line = tcp[:, :2] - sh
    end = tcp[:, :2] - line * np.minimum(1.0, RC.HAND_LENGTH / np.maximum(np.linalg.norm(line, axis=1),
                                                                           1e-9))[:, None]
    hr, dzr = h[block], dz[block]
    out = np.zeros((len(rows), RC.N_CANDIDATE), dtype=np.float32)
    out[:, 0] = free_all[rows]
    out[:, 1], out[:, 2], out[:, 3], out[:, 4] = hd, dzr, np.hypot(hd, dzr), off
    out[:, 5], out[:, 6] = np.cos(bearing), np.sin(bearing)
    # The ring's reach and corridors where the shoulder recomputed from the base is the
    # same to the bit (~65 % of the rows): so are the segments and their results; only
    # the other rows are computed again.
    out[:, 7:10] = ring[:, rows // ny].T
    redo = np.nonzero((sx != ring_sh[rows, 0]) | (sy != ring_sh[rows, 1]))[0]
    if len(redo):
        out[redo, 7] = RC.over_length(sh[redo], tcp[redo, :2], env.floor[:env.n_tables])
        out[redo, 8], out[redo, 9] = _corridors(sh[redo], end[redo], env, hr[redo])
    out[:, 10], out[:, 11] = hr, bottom
    out[:, 12] = np.array([RG.outer_radius(z) for z in dz])[block]
    rel = np.array([geo[di][1] for di in dirs])[block] - yaw
    out[:, 13], out[:, 14], out[:, 15], out[:, 16] = np.cos(rel), np.sin(rel), np.cos(2 * rel), np.sin(2 * rel)
    flat = np.zeros((len(all_bases), RC.N_CANDIDATE), dtype=np.float32)
    flat[rows] = out
    grid[dirs] = flat.reshape(len(dirs), ng, RC.N_CANDIDATE)


def _ring_corridors(sh: np.ndarray, tcps: np.ndarray, h: np.ndarray, env, need: np.ndarray) -> np.ndarray:
    """(3, len(sh)): reach_features' reach over the tables and its two corridor tests for
    the ring's shoulders `sh` (N_GRID // N_YAWS per direction, tool points `tcps` and tool
    heights `h` per direction), computed for the rows `need` only (0 elsewhere)."""
    per = RC.N_GRID // RC.N_YAWS
    out = np.zeros((3, len(sh)))
    a, tcp = sh[need], tcps[need // per]
    line = tcp - a
    end = tcp - line * np.minimum(1.0, RC.HAND_LENGTH / np.linalg.norm(line, axis=1))[:, None]
    out[0, need] = RC.over_length(a, tcp, env.floor[:env.n_tables])
    out[1, need], out[2, need] = _corridors(a, end, env, h[need // per])
    return out


def _reach_rows(size, bottom, geo, rings, free_of, corridors) -> np.ndarray:
    """reach.reach_features from the shared pieces, the directions side by side. Exact: a
    mean of booleans is their count over their number (integers in float64), a min is a
    min; the reference's empty cases get its defaults."""
    out = np.zeros((len(DIRECTIONS), RC.N_RING), dtype=np.float32)
    for di in range(len(DIRECTIONS)):
        if geo[di][0] is not None:
            out[di, 9] = bottom + geo[di][0][2]
            if di not in rings:
                out[di, 6], out[di, 7], out[di, 12], out[di, 15], out[di, 19] = 1.5, math.pi, 1.5, 1.5, 1.5
    dirs = list(rings)
    if not dirs:
        return out
    free = np.stack([free_of[di] for di in dirs])
    rr = np.stack([rings[di][1] for di in dirs])
    off = np.stack([rings[di][2] for di in dirs])
    over_all = np.stack([corridors[di][0] for di in dirs])
    low_all = np.stack([corridors[di][1] for di in dirs]) > 0
    tall_all = np.stack([corridors[di][2] for di in dirs]) > 0
    top = np.array([DIRECTIONS[di] is Direction.PZ for di in dirs])

    def frac(m, of):
        n = of.sum(axis=1)
        return np.where(n > 0, (m & of).sum(axis=1) / np.maximum(n, 1), 0.0)

    def least(v, m, default):
        return np.where(m.any(axis=1), np.where(m, v, np.inf).min(axis=1), default)

    narrow = (off < math.radians(35)) | top[:, None]
    o = np.zeros((len(dirs), RC.N_RING))
    o[:, 0] = 1.0
    o[:, 1] = free.sum(axis=1) / free.shape[1]
    bands = np.digitize(rr, RC.RADIUS_BANDS)
    for k in range(4):
        o[:, 2 + k] = frac(free, bands == k)
    o[:, 6] = least(rr, free, 1.5)
    o[:, 7] = np.where(top, 0.0, least(off, free, math.pi))
    with np.errstate(invalid="ignore", divide="ignore"):       # the reference's mean of nothing: nan
        side8 = (free & (off < math.radians(35))).sum(axis=1) / (off < math.radians(35)).sum(axis=1)
    o[:, 8] = np.where(top, o[:, 1], side8)
    o[:, 10] = rr.max(axis=1)
    o[:, 11] = (free.reshape(len(dirs), RC.N_RADII, RC.N_ANGLES, RC.N_YAWS).sum(axis=(1, 3))
                / (RC.N_RADII * RC.N_YAWS)).max(axis=1)
    o[:, 12] = least(over_all, free, 1.5)
    o[:, 13] = frac(over_all < 0.2, free)
    o[:, 14] = frac(over_all < 0.35, free)
    o[:, 15] = least(over_all, free & narrow, 1.5)
    o[:, 16] = frac(low_all, free)
    o[:, 17] = frac(low_all & (over_all < 0.35), free)
    o[:, 18] = frac(tall_all, free)
    o[:, 19] = least(over_all, free & low_all, 1.5)
    o[:, 9] = out[dirs, 9]
    out[dirs] = o
    return out
