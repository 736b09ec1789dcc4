"""Planar geometry of scene solids: oriented rectangles with a height range.

Used by scene validation (before any simulator exists) and by the generators, so both
agree exactly on what overlaps, what is supported and what is off its table; and
`rects_overlap`, the vectorised test of the base's footprint against the floor's rectangles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Solid:
    """A box standing upright: centre (x, y), yaw, half-extents (hx, hy), z from z0 to z1."""

    name: str
    x: float
    y: float
    yaw: float
    hx: float
    hy: float
    z0: float
    z1: float

    def corners(self) -> list[tuple[float, float]]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        out = []
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            dx, dy = sx * self.hx, sy * self.hy
            out.append((self.x + c * dx - s * dy, self.y + s * dx + c * dy))
        return out

    def axes(self) -> list[tuple[float, float]]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return [(c, s), (-s, c)]

    def contains_xy(self, px: float, py: float, tol: float = 0.0) -> bool:
        """Whether a point lies inside the rectangle grown by tol."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = px - self.x, py - self.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return abs(lx) <= self.hx + tol and abs(ly) <= self.hy + tol


def _project(corners, axis) -> tuple[float, float]:
    vals = [x * axis[0] + y * axis[1] for x, y in corners]
    return min(vals), max(vals)


def planar_penetration(a: Solid, b: Solid) -> float:
    """Separating-axis test: depth of overlap of the two rectangles (<= 0 when apart)."""
    ca, cb = a.corners(), b.corners()
    depth = math.inf
    for axis in a.axes() + b.axes():
        a0, a1 = _project(ca, axis)
        b0, b1 = _project(cb, axis)
        depth = min(depth, min(a1, b1) - max(a0, b0))
    return depth


def penetration(a: Solid, b: Solid) -> float:
    """Overlap depth in 3D (the smaller of the planar and the vertical overlap; <= 0 apart)."""
    dz = min(a.z1, b.z1) - max(a.z0, b.z0)
    return min(dz, planar_penetration(a, b))


def gap(a: Solid, b: Solid) -> float:
    """A lower bound on the planar distance between two rectangles (0 when they overlap)."""
    return max(0.0, -planar_penetration(a, b))


def rects_overlap(dx, dy, yaw_a, hx_a, hy_a, yaw_b, hx_b, hy_b, touching: bool = True, tol: float = 0.0):
    """Separating-axis test of two oriented rectangles, element-wise over NumPy broadcasting:
    A (yaw_a, half extents hx_a, hy_a) and B, B's centre at (dx, dy) from A's.

    The one rectangle test of the base's footprint: the reach-ring features
    (heuristics/reach.py, oneview.py, the policy's straight drive) count touching as
    overlapping (`touching=True`: apart only beyond the sum of the projections); the planar
    base paths (world/planar.py) count touching as free (`touching=False`), and so an overlap
    of up to `tol`."""
    sep = False
    for a in (yaw_a, yaw_a + math.pi / 2, yaw_b, yaw_b + math.pi / 2):
        pa = hx_a * np.abs(np.cos(yaw_a - a)) + hy_a * np.abs(np.sin(yaw_a - a))
        pb = hx_b * np.abs(np.cos(yaw_b - a)) + hy_b * np.abs(np.sin(yaw_b - a))
        d = np.abs(dx * np.cos(a) + dy * np.sin(a))
        sep = sep | (d > pa + pb if touching else d >= pa + pb - tol)
    return ~sep
