"""Where a seed puts a box on a surface: the placement stream's map, as plain geometry.

A seed s in [0,1]^3: yaw = (2 s2 - 1) pi; (x, y) spans the surface's rectangle shrunk by
the box's footprint at that yaw, so every seed gives a pose whose footprint lies inside.
Used by the place stream (streams/place.py) and by the learned policy to score seeds.
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world.goals import surface_rect


def placement_from_seed(spec, obj: str, surface: str, seed, size=None
                        ) -> tuple[float, float, float, float] | None:
    """(x, y, centre z, yaw) of box `obj` (of `size`, else the spec's) on `surface` for a
    seed, or None when the box is wider than the surface at that yaw. KeyError for an
    unknown surface."""
    return placements_from_seeds(spec, obj, surface, [seed], size)[0]


def placements_from_seeds(spec, obj: str, surface: str, seeds, size=None) -> list:
    """placement_from_seed for many seeds in one pass (a policy ranks 128 seeds per
    placement; one at a time was ~2 ms). The cosines are libm's, one by one: NumPy's
    vector ones may differ in the last bit, and the stream maps single seeds with these."""
    sx, sy, sz = size if size is not None else spec.box(obj).size
    table, (x0, y0, x1, y1) = surface_rect(spec, surface)
    s = np.clip(np.asarray(seeds, dtype=float).reshape(len(seeds), -1)[:, :3], 0.0, 1.0)
    yaw = (2 * s[:, 2] - 1) * math.pi
    c = np.abs([math.cos(a) for a in yaw.tolist()])
    n = np.abs([math.sin(a) for a in yaw.tolist()])
    ex, ey = (c * sx + n * sy) / 2, (n * sx + c * sy) / 2
    fits = ~((x1 - x0 < 2 * ex) | (y1 - y0 < 2 * ey))
    x = x0 + ex + s[:, 0] * (x1 - x0 - 2 * ex)
    y = y0 + ey + s[:, 1] * (y1 - y0 - 2 * ey)
    z = round(float(spec.support_top(table) + sz / 2), 5)
    return [(round(a, 5), round(b, 5), z, round(w, 5)) if ok else None
            for ok, a, b, w in zip(fits.tolist(), x.tolist(), y.tolist(), yaw.tolist())]
