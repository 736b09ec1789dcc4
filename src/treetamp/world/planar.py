"""Exact planar geometry for base motion: footprints, configuration-space obstacles, paths.

The base drives on a floor of rectangles (tables, floor-standing obstacles, boxes) with a
rectangular footprint. At a fixed yaw the configuration-space obstacle of a rectangle is
the Minkowski sum rectangle (+) (-footprint): a convex polygon of at most 8 vertices, so a
shortest translation is a polyline through their vertices (visibility graph). Turning
needs the swept footprint free; the disc round the base's origin through the footprint's
farthest corner contains the footprint at every yaw, so where the disc is free the base may
turn by any angle. The search (A* over a three-layer visibility graph) therefore
translates at the start yaw, turns only inside disc-free space, and translates at the goal
yaw: every path it returns is collision-free for the footprint (the disc is approximated
by a circumscribed polygon, which only makes it larger). It can miss paths that must turn
in a space narrower than the disc; the caller falls back to sampling then.

Nothing here imports pybullet: this is plain geometry on the scene file's own numbers.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from treetamp.world.geometry import rects_overlap

TOL = 1e-9             # m: a path may touch a grown obstacle's boundary, never enter it
DISC_SIDES = 16        # polygon circumscribing the turning disc
MAX_TURN_STEP = math.pi / 2   # waypoints split a turn so no step is ambiguous in direction


@dataclass(frozen=True)
class Rect:
    """An oriented rectangle on the floor: centre, yaw, half extents."""

    name: str
    x: float
    y: float
    yaw: float
    hx: float
    hy: float

    def corners(self) -> np.ndarray:
        return _box_corners(self.x, self.y, self.yaw, self.hx, self.hy)


@dataclass(frozen=True)
class Footprint:
    """The robot's outline in its base frame: a rectangle centred at (cx, cy), already grown
    by whatever clearance it must keep."""

    cx: float
    cy: float
    hx: float
    hy: float

    @property
    def radius(self) -> float:
        """Radius about the base origin that holds the footprint at every yaw."""
        return math.hypot(abs(self.cx) + self.hx, abs(self.cy) + self.hy)

    def corners(self, yaw: float) -> np.ndarray:
        c, s = math.cos(yaw), math.sin(yaw)
        return _box_corners(c * self.cx - s * self.cy, s * self.cx + c * self.cy, yaw, self.hx, self.hy)


@dataclass(frozen=True)
class PlanarPath:
    waypoints: tuple[tuple[float, float, float], ...]   # (x, y, yaw), yaw wrapped
    length: float                                       # m travelled in the plane


@dataclass(frozen=True)
class PlanarFailure:
    reason: str          # "start-blocked", "goal-blocked" or "no-path"
    body: str            # the obstacle at fault ("" for no-path)
    detail: str


def _box_corners(x: float, y: float, yaw: float, hx: float, hy: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def wrap(yaw: float) -> float:
    d = (yaw + math.pi) % (2 * math.pi) - math.pi
    return d if d != -math.pi else math.pi


def minkowski(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minkowski sum of two convex polygons given counter-clockwise: their edges merged by
    angle from each one's lowest vertex (linear, no hull needed); collinear points dropped."""
    starts, edges = [], []
    for poly in (np.asarray(a, dtype=float), np.asarray(b, dtype=float)):
        k = int(np.lexsort((poly[:, 0], poly[:, 1]))[0])      # lowest, then leftmost
        poly = np.roll(poly, -k, axis=0)
        starts.append(poly[0])
        edges.append(np.roll(poly, -1, axis=0) - poly)
    e = np.concatenate(edges)
    e = e[np.hypot(e[:, 0], e[:, 1]) > 1e-12]
    e = e[np.argsort(np.arctan2(e[:, 1], e[:, 0]) % (2 * math.pi), kind="stable")]
    pts = starts[0] + starts[1] + np.vstack([np.zeros((1, 2)), np.cumsum(e[:-1], axis=0)])
    prev, nxt = np.roll(e, 1, axis=0), e
    keep = prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0] > 1e-12
    return pts[keep]


def disc_polygon(radius: float, sides: int = DISC_SIDES) -> np.ndarray:
    """Regular polygon circumscribing the disc (so it contains it)."""
    r = radius / math.cos(math.pi / sides)
    a = (np.arange(sides) + 0.5) * (2 * math.pi / sides)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


class Layer:
    """Convex polygons (one per obstacle) as half-planes n . x <= d, padded to one face count."""

    def __init__(self, names: list[str], polygons: list[np.ndarray]) -> None:
        self.names = names
        self.vertices = polygons
        k = max((len(p) for p in polygons), default=1)
        self.n = np.zeros((len(polygons), k, 2))
        self.d = np.ones((len(polygons), k))           # padding faces 0 . x <= 1 hold everywhere
        for i, poly in enumerate(polygons):
            e = np.roll(poly, -1, axis=0) - poly
            nrm = np.stack([e[:, 1], -e[:, 0]], axis=1)   # outward for a counter-clockwise hull
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
            self.n[i, :len(poly)] = nrm
            self.d[i, :len(poly)] = np.einsum("kc,kc->k", nrm, poly)
        self.nt = self.n.reshape(-1, 2).T.copy()         # (2, P K) for one matrix product

    @classmethod
    def of(cls, rects: tuple[Rect, ...], shape: np.ndarray) -> "Layer":
        """C-obstacles of the rectangles for a robot outline `shape` (points, base frame)."""
        return cls([r.name for r in rects], [minkowski(r.corners(), -shape) for r in rects])

    def inside(self, pts: np.ndarray) -> np.ndarray:
        """(M, P) whether each point lies strictly inside each polygon."""
        if not len(self.names):
            return np.zeros((len(pts), 0), dtype=bool)
        s = np.einsum("pkc,mc->mpk", self.n, pts) - self.d[None]
        return (s < -TOL).all(axis=2)

    def _clip(self, p: np.ndarray, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M, P) entry and exit parameters of each segment p -> qs[m] through each polygon
        (Cyrus-Beck clipping against the shrunk half-planes, all at once); it crosses a
        polygon's interior where lo < hi."""
        m, (n_poly, k) = len(qs), self.d.shape
        num = (self.d - TOL - self.n @ p).ravel()               # (P K,)
        den = (qs - p) @ self.nt                                # (M, P K)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        enter = np.where(den < -1e-15, t, -np.inf)
        # A face the segment runs parallel to and beyond: that polygon cannot block it.
        leave = np.where(den > 1e-15, t, np.where((np.abs(den) <= 1e-15) & (num <= 0), -np.inf, np.inf))
        lo = np.maximum(enter.reshape(m, n_poly, k).max(axis=2), 0.0)
        hi = np.minimum(leave.reshape(m, n_poly, k).min(axis=2), 1.0)
        return lo, hi

    def visible(self, p: np.ndarray, qs: np.ndarray) -> np.ndarray:
        """(M,) whether each segment p -> qs[m] avoids every polygon's interior."""
        if not len(self.names) or not len(qs):
            return np.ones(len(qs), dtype=bool)
        lo, hi = self._clip(p, qs)
        return ~(lo < hi - 1e-12).any(axis=1)

    def clear_fraction(self, p: np.ndarray, q: np.ndarray) -> float:
        """How far (0..1) along p -> q the segment stays out of every polygon's interior."""
        if not len(self.names):
            return 1.0
        lo, hi = self._clip(p, np.asarray(q, dtype=float)[None])
        hit = lo[0] < hi[0] - 1e-12
        return float(lo[0][hit].min()) if hit.any() else 1.0


def footprint_hits(poses: np.ndarray, rects: tuple[Rect, ...], foot: Footprint) -> np.ndarray:
    """(N,) index of the first rectangle each pose's footprint overlaps, -1 where free
    (geometry.rects_overlap; touching, or an overlap of up to TOL, counts as free)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    out = np.full(len(poses), -1)
    if not rects or not len(poses):
        return out
    yaw = poses[:, 2][:, None]
    c, s = np.cos(yaw), np.sin(yaw)
    fx = poses[:, 0][:, None] + c * foot.cx - s * foot.cy              # (N, 1) footprint centres
    fy = poses[:, 1][:, None] + s * foot.cx + c * foot.cy
    r = np.array([(q.x, q.y, q.yaw, q.hx, q.hy) for q in rects])
    rx, ry, ryaw, rhx, rhy = (r[:, i][None, :] for i in range(5))    # (1, M)
    hit = rects_overlap(rx - fx, ry - fy, yaw, foot.hx, foot.hy, ryaw, rhx, rhy, touching=False, tol=TOL)
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), first, -1)


def uncovered(rects: tuple[Rect, ...]) -> tuple[Rect, ...]:
    """The rectangles not inside another one (a box on its table): leaving those out changes
    no free space, and they are most of a cluttered scene. Every pair at once (a sorting
    table of 20 boxes: 3.5 ms one pair at a time)."""
    if len(rects) < 2:
        return tuple(rects)
    pts = np.array([r.corners() for r in rects])                      # (M, 4, 2)
    cs = np.array([(math.cos(r.yaw), math.sin(r.yaw)) for r in rects])
    c, s = cs[:, 0][:, None, None], cs[:, 1][:, None, None]           # container j: (M, 1, 1)
    dx = pts[None, :, :, 0] - np.array([r.x for r in rects])[:, None, None]   # (j, i, 4)
    dy = pts[None, :, :, 1] - np.array([r.y for r in rects])[:, None, None]
    lx, ly = dx * c + dy * s, -dx * s + dy * c
    hx = np.array([r.hx for r in rects])[:, None, None]
    hy = np.array([r.hy for r in rects])[:, None, None]
    inside = ((np.abs(lx) <= hx) & (np.abs(ly) <= hy)).all(axis=2)    # (j, i): i inside j
    np.fill_diagonal(inside, False)
    return tuple(r for r, covered in zip(rects, inside.any(axis=0)) if not covered)


def plan(start, goal, rects: tuple[Rect, ...], foot: Footprint) -> PlanarPath | PlanarFailure:
    """Shortest translate-turn-translate path (see the module docstring) from start to goal,
    both (x, y, yaw); turning is only allowed where the footprint's disc is free."""
    rects = uncovered(rects)
    x0, y0, a0 = (float(v) for v in start)
    x1, y1, a1 = (float(v) for v in goal)
    turn = wrap(a1 - a0)
    shapes = [foot.corners(a0)]
    if abs(turn) > 1e-9:
        shapes += [disc_polygon(foot.radius), foot.corners(a1)]
    layers = [Layer.of(rects, s) for s in shapes]
    for label, pt, layer in (("start", (x0, y0), layers[0]), ("goal", (x1, y1), layers[-1])):
        hit = layer.inside(np.array([pt]))[0]
        if hit.any():
            body = layer.names[int(np.argmax(hit))]
            return PlanarFailure(f"{label}-blocked", body, f"footprint at the {label} overlaps {body}")
    pts = np.array([(x0, y0), (x1, y1)] + [v for layer in layers for poly in layer.vertices for v in poly])
    origin = np.array([-1, -1] + [k for k, layer in enumerate(layers) for poly in layer.vertices for _ in poly])
    free = np.stack([~layer.inside(pts).any(axis=1) for layer in layers])     # (L, n)
    # A shortest path in one layer bends only at that layer's vertices and ends at a layer
    # change, which happens at a disc-layer vertex: other points are never needed there.
    free &= np.stack([(origin < 0) | (origin == k) | (origin == 1) for k in range(len(layers))])
    found = _astar(pts, free, layers)
    if found is None:
        return PlanarFailure("no-path", "", f"no translate-turn-translate path among {len(rects)} obstacles")
    path = _to_path(pts, found, a0, turn)
    return _spread_turns(path, layers[1]) if len(layers) == 3 else path


def _astar(pts: np.ndarray, free: np.ndarray, layers: list[Layer]) -> list[tuple[int, int]] | None:
    """States (point, layer); moves stay in a layer, a layer change (zero cost) needs the
    point free in the next layer. Start (0, 0), goal (1, last)."""
    goal_state = (1, len(layers) - 1)
    h = np.hypot(*(pts - pts[1]).T)
    best = {(0, 0): 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {(0, 0): None}
    heap = [(h[0], -0.0, 0, 0)]   # ties: the deeper state first
    done: set[tuple[int, int]] = set()
    while heap:
        _, neg_g, i, l = heapq.heappop(heap)
        g = -neg_g
        if (i, l) in done:
            continue
        done.add((i, l))
        if (i, l) == goal_state:
            out, s = [], goal_state
            while s is not None:
                out.append(s)
                s = parent[s]
            return out[::-1]
        nxt: list[tuple[int, int, float]] = []
        if l + 1 < len(layers) and free[l + 1, i]:
            nxt.append((i, l + 1, g))
        cand = np.flatnonzero(free[l])
        cand = cand[cand != i]
        vis = cand[layers[l].visible(pts[i], pts[cand])]
        dist = np.hypot(*(pts[vis] - pts[i]).T)
        nxt += [(int(j), l, g + float(dj)) for j, dj in zip(vis, dist)]
        for j, lj, gj in nxt:
            if gj < best.get((j, lj), math.inf) - 1e-12 and (j, lj) not in done:
                best[(j, lj)] = gj
                parent[(j, lj)] = (i, l)
                heapq.heappush(heap, (gj + h[j], -gj, j, lj))
    return None


def _to_path(pts: np.ndarray, states: list[tuple[int, int]], a0: float, turn: float) -> PlanarPath:
    """Waypoints with yaw: the start yaw in layer 0, the goal yaw in the last layer, and in
    the disc layer a turn spread over its length (or made in place where it has none)."""
    seq = [(pts[i], l) for i, l in states]
    xy = [p for p, _ in seq]
    steps = [float(np.hypot(*(b - a))) for a, b in zip(xy, xy[1:])]
    length = sum(steps)
    if len(set(l for _, l in seq)) == 1:        # no turn needed
        return PlanarPath(tuple((float(p[0]), float(p[1]), wrap(a0)) for p in _dedupe(xy)), length)
    # Arc length covered inside the disc layer (moves from a layer-1 state to a layer-1 state).
    disc_len = sum(d for d, (_, la), (_, lb) in zip(steps, seq, seq[1:]) if la == lb == 1)
    out: list[tuple[float, float, float]] = []
    done = 0.0
    for k, (p, l) in enumerate(seq):
        if k and l == seq[k - 1][1] == 1:
            done += steps[k - 1]
        if l == 0:
            frac = 0.0
        elif l == 2:
            frac = 1.0
        else:
            frac = done / disc_len if disc_len > 0 else 0.0
        out.append((float(p[0]), float(p[1]), a0 + turn * frac))
    way = [(float(x), float(y), wrap(a)) for x, y, a in _dedupe_poses(_split_turns(out))]
    return PlanarPath(tuple(way), length)


TURN_RUN = 0.02 / 0.05      # m of travel per rad of turn at which turning costs no extra check


def _spread_turns(path: PlanarPath, disc: Layer) -> PlanarPath:
    """Spread a turn made in place over the neighbouring straight runs, as far as their disc
    stays free: the replay checks max(distance, turn) steps per edge, not their sum, so a
    turn made while driving is checked (nearly) for free."""
    way = list(path.waypoints)
    k = 0
    while k < len(way) - 1:
        j = k
        while j + 1 < len(way) and way[j + 1][:2] == way[k][:2]:
            j += 1
        if j == k:
            k += 1
            continue
        p = np.array(way[k][:2])
        turn = sum(wrap(way[m + 1][2] - way[m][2]) for m in range(k, j))
        need = TURN_RUN * abs(turn)
        fwd = bwd = 0.0
        if j + 1 < len(way):
            q = np.array(way[j + 1][:2])
            fwd = min(need, disc.clear_fraction(p, q) * float(np.hypot(*(q - p))))
        r = np.array(way[k - 1][:2]) if k else p
        if k:
            bwd = min(need - fwd, disc.clear_fraction(p, r) * float(np.hypot(*(r - p))))
        if fwd + bwd <= 1e-6:
            k = j + 1
            continue
        a0, a1 = way[k][2], way[k][2] + turn
        mid = a0 + turn * bwd / (fwd + bwd)
        new: list[tuple[float, float, float]] = []
        if bwd > 1e-9:
            u = p + (r - p) / float(np.hypot(*(r - p))) * bwd
            new.append((float(u[0]), float(u[1]), a0))
        new.append((float(p[0]), float(p[1]), mid if bwd > 1e-9 else a0))
        if fwd > 1e-9:
            u = p + (q - p) / float(np.hypot(*(q - p))) * fwd
            new.append((float(u[0]), float(u[1]), a1))
        else:
            new.append((float(p[0]), float(p[1]), a1))
        new = _split_turns(new)
        way[k:j + 1] = [(x, y, wrap(a)) for x, y, a in new]
        k += len(new)
    return PlanarPath(tuple(_dedupe_poses(way)), path.length)


def _split_turns(poses: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """Extra waypoints so no step turns by more than MAX_TURN_STEP (yaws unwrapped); the
    given poses stay exactly as they are."""
    out = [poses[0]]
    for x, y, a in poses[1:]:
        px, py, pa = out[-1]
        n = max(1, math.ceil(abs(a - pa) / MAX_TURN_STEP - 1e-9))
        out += [(px + (x - px) * m / n, py + (y - py) * m / n, pa + (a - pa) * m / n) for m in range(1, n)]
        out.append((x, y, a))
    return out


def _dedupe(xy: list[np.ndarray]) -> list[np.ndarray]:
    out = [xy[0]]
    for p in xy[1:]:
        if float(np.hypot(*(p - out[-1]))) > 1e-12:
            out.append(p)
    return out


def _dedupe_poses(poses: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    out = [poses[0]]
    for q in poses[1:]:
        if max(abs(q[0] - out[-1][0]), abs(q[1] - out[-1][1]), abs(q[2] - out[-1][2])) > 1e-12:
            out.append(q)
    return out
