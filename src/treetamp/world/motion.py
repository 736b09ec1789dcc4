"""Motion planning primitives: dense edge checks, RRT-Connect, shortcutting.

Configurations are numpy vectors. `diff(a, b)` gives b - a (wrapping angles where the
space has them); `resolution` per coordinate says how far one step may move (e.g. 2 cm
and 0.05 rad), so an edge is checked at ceil(max_i |d_i| / res_i) points.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from treetamp.world.types import angle_diff

Conf = np.ndarray
Diff = Callable[[Conf, Conf], np.ndarray]

# The densify resolutions, one for planning (the streams) and the replay's check
# (world/validate.py): every point the replay checks lies on an edge checked as densely.
BASE_RES = np.array([0.02, 0.02, 0.05])      # m, m, rad of the base (x, y, yaw)
ARM_RES = np.full(7, 0.05)                   # rad per arm joint
BASE_RES.flags.writeable = ARM_RES.flags.writeable = False


def plain_diff(a: Conf, b: Conf) -> np.ndarray:
    return b - a


def base_diff(a: Conf, b: Conf) -> np.ndarray:
    """b - a for base poses (x, y, yaw), the yaw difference wrapped to (-pi, pi]."""
    d = b - a
    d[2] = angle_diff(b[2], a[2])
    return d


def steps(a: Conf, b: Conf, diff: Diff, resolution: np.ndarray) -> int:
    return max(1, int(math.ceil(float(np.max(np.abs(diff(a, b)) / resolution)) - 1e-9)))


def interpolate(a: Conf, b: Conf, diff: Diff, resolution: np.ndarray) -> list[Conf]:
    """Points from a (excluded) to b (included), no two more than one resolution apart."""
    d = diff(a, b)
    n = steps(a, b, diff, resolution)
    return [a + d * (k / n) for k in range(1, n + 1)]


def edge_free(a: Conf, b: Conf, free: Callable[[Conf], bool], diff: Diff,
              resolution: np.ndarray) -> bool:
    """Dense check of the segment; tests the midpoint order-free (bisection) to fail early."""
    pts = interpolate(a, b, diff, resolution)
    order = _bisection_order(len(pts))
    return all(free(pts[i]) for i in order)


def via_path(start: Conf, goal: Conf, vias: Sequence[Conf], free: Callable[[Conf], bool], diff: Diff,
             resolution: np.ndarray) -> list[Conf] | None:
    """start -> v -> goal through the first of `vias` whose two straight edges are free: a
    fixed intermediate posture is far cheaper than sampling where it serves."""
    for v in vias:
        if free(v) and edge_free(start, v, free, diff, resolution) and edge_free(v, goal, free, diff, resolution):
            return [start, v, goal]
    return None


def _bisection_order(n: int) -> list[int]:
    out, seen, queue = [], set(), [(0, n - 1)]
    while queue:
        lo, hi = queue.pop(0)
        if lo > hi:
            continue
        mid = (lo + hi) // 2
        if mid not in seen:
            seen.add(mid)
            out.append(mid)
        queue.append((lo, mid - 1))
        queue.append((mid + 1, hi))
    return out


def rrt_connect(start: Conf, goal: Conf, sample: Callable[[], Conf], free: Callable[[Conf], bool],
                diff: Diff, resolution: np.ndarray, step_size: float, rng: np.random.Generator,
                max_iterations: int = 400) -> list[Conf] | None:
    """Bidirectional RRT (Kuffner & LaValle 2000); `step_size` is in resolution units.

    Returns a path start..goal or None when it gave up."""
    trees = ([start], [goal])
    parents: tuple[list[int], list[int]] = ([-1], [-1])
    scale = 1.0 / resolution

    def nearest(tree: list[Conf], q: Conf) -> int:
        arr = np.asarray(tree)
        d = np.asarray([diff(t, q) for t in tree]) if diff is not plain_diff else q - arr
        return int(np.argmin(np.max(np.abs(d) * scale, axis=1)))

    def extend_towards(t: int, q: Conf, connect: bool) -> tuple[int, bool]:
        """Grow tree t towards q; returns (index of last new node or -1, reached q)."""
        tree, par = trees[t], parents[t]
        i = nearest(tree, q)
        last = -1
        while True:
            cur = tree[i]
            d = diff(cur, q)
            n = float(np.max(np.abs(d) * scale))
            reached = n <= step_size
            nxt = q if reached else cur + d * (step_size / n)
            if not edge_free(cur, nxt, free, diff, resolution):
                return last, False
            tree.append(nxt)
            par.append(i)
            i = last = len(tree) - 1
            if reached or not connect:
                return last, reached

    for it in range(max_iterations):
        a = it % 2
        q = sample()
        if not free(q):
            continue
        new, _ = extend_towards(a, q, connect=False)
        if new < 0:
            continue
        other, reached = extend_towards(1 - a, trees[a][new], connect=True)
        if reached:
            path_a = _trace(trees[a], parents[a], new)
            path_b = _trace(trees[1 - a], parents[1 - a], other)
            path = path_a[::-1] + path_b[1:]
            return path if a == 0 else path[::-1]
    return None


def _trace(tree: list[Conf], parents: list[int], i: int) -> list[Conf]:
    out = []
    while i >= 0:
        out.append(tree[i])
        i = parents[i]
    return out


def shortcut(path: list[Conf], free: Callable[[Conf], bool], diff: Diff, resolution: np.ndarray,
             rng: np.random.Generator, attempts: int = 30) -> list[Conf]:
    """Random shortcutting: replace sub-paths by straight edges where those are free."""
    path = list(path)
    for _ in range(attempts):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), size=2, replace=False))
        if j - i < 2:
            continue
        if edge_free(path[i], path[j], free, diff, resolution):
            path = path[:i + 1] + path[j:]
    return path


def densify(path: Sequence[Conf], diff: Diff, resolution: np.ndarray) -> list[Conf]:
    out = [path[0]]
    for a, b in zip(path, path[1:]):
        out.extend(interpolate(a, b, diff, resolution))
    return out
