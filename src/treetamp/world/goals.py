"""Scene goals: `(Holding B)`, `(On B S)` and `(and ...)` of them (DESIGN §11).

S is a table (its top) or a region (an axis-aligned rectangle on a table top, world
coordinates, not a collision body). `(On B S)` holds when B rests on S's table, its
bottom within 5 mm of the top, and its footprint inside S. Pure geometry: the checks of
a final state take box poses from a World but import no simulator themselves.
"""
from __future__ import annotations

import math
import re

from treetamp.world.geometry import Solid, penetration

_TOKEN = re.compile(r"\(|\)|[^\s()]+")
FORMS = "(Holding BOX), (On BOX SURFACE) or (and ...) of them"
Z_TOL = 0.005          # m: a placed box rests on its table within this
XY_TOL = 0.001         # m: the footprint may stick out of a region this much (rounding)
OVERLAP_TOL = 0.002    # m: two boxes interpenetrate when deeper than this

GoalFact = tuple[str, ...]        # ("holding", box) or ("on", box, surface)


def parse_goal(text: str) -> tuple[GoalFact, ...]:
    """The goal's facts; ValueError naming what is wrong for any other form."""
    toks = _TOKEN.findall(text)

    def fact(start: int) -> tuple[GoalFact, int]:
        if start + 1 >= len(toks) or toks[start] != "(":
            raise ValueError(f"expected {FORMS}, got {text.strip()!r}")
        head = toks[start + 1].lower()
        if head == "holding":
            if len(toks) > start + 3 and toks[start + 3] == ")" and toks[start + 2] not in ("(", ")"):
                return ("holding", toks[start + 2]), start + 4
            raise ValueError(f"(Holding ...) takes one box, in {text.strip()!r}")
        if head == "on":
            if len(toks) > start + 4 and toks[start + 4] == ")" and all(
                    t not in ("(", ")") for t in toks[start + 2:start + 4]):
                return ("on", toks[start + 2], toks[start + 3]), start + 5
            raise ValueError(f"(On ...) takes a box and a surface, in {text.strip()!r}")
        raise ValueError(f"unknown goal fact {toks[start + 1]!r}: expected {FORMS}")

    if len(toks) > 1 and toks[0] == "(" and toks[1].lower() == "and":
        facts, pos = [], 2
        while pos < len(toks) and toks[pos] != ")":
            f, pos = fact(pos)
            facts.append(f)
        if pos != len(toks) - 1 or not facts:
            raise ValueError(f"expected (and FACT ...) with at least one fact, got {text.strip()!r}")
        return tuple(facts)
    f, pos = fact(0)
    if pos != len(toks):
        raise ValueError(f"unexpected text after the goal fact in {text.strip()!r}")
    return (f,)


def goal_problems(spec) -> list[str]:
    """What is wrong with the scene's goal: its form, unknown boxes or surfaces."""
    try:
        facts = parse_goal(spec.goal)
    except ValueError as exc:
        return [str(exc)]
    boxes = {b.name for b in spec.boxes}
    surfaces = {t.name for t in spec.tables} | {r.name for r in spec.regions}
    out = []
    for f in facts:
        if f[1] not in boxes:
            out.append(f"goal names unknown box {f[1]!r} (boxes: {', '.join(sorted(boxes)) or 'none'})")
        if f[0] == "on" and f[2] not in surfaces:
            out.append(f"goal names unknown surface {f[2]!r} (tables and regions: "
                       f"{', '.join(sorted(surfaces)) or 'none'})")
    held = [f[1] for f in facts if f[0] == "holding"]
    if len(held) > 1:
        out.append(f"the hand holds one box; the goal wants {', '.join(held)}")
    return out


def region_problems(spec) -> list[tuple[int, str, str]]:
    """(region index, field, message) for regions on unknown tables or off their table."""
    tables = {t.name: t for t in spec.tables}
    names = {t.name for t in spec.tables} | {b.name for b in spec.boxes} | {o.name for o in spec.obstacles}
    out = []
    seen: set[str] = set()
    for i, r in enumerate(spec.regions):
        if r.name in names or r.name in seen or r.name == "floor":
            out.append((i, "name", f"region name {r.name!r} is already used"))
        seen.add(r.name)
        t = tables.get(r.on)
        if t is None:
            out.append((i, "on", f"region {r.name} is on unknown table {r.on!r} "
                                 f"(tables: {', '.join(sorted(tables)) or 'none'})"))
            continue
        lo = (t.center[0] - t.size[0] / 2, t.center[1] - t.size[1] / 2)
        hi = (t.center[0] + t.size[0] / 2, t.center[1] + t.size[1] / 2)
        rlo = (r.center[0] - r.size[0] / 2, r.center[1] - r.size[1] / 2)
        rhi = (r.center[0] + r.size[0] / 2, r.center[1] + r.size[1] / 2)
        if any(rlo[k] < lo[k] - XY_TOL or rhi[k] > hi[k] + XY_TOL for k in (0, 1)):
            out.append((i, "center", f"region {r.name} reaches off table {t.name}"))
    return out


def surface_rect(spec, surface: str) -> tuple[str, tuple[float, float, float, float]]:
    """(table name, (xmin, ymin, xmax, ymax)) of a table's top or a region."""
    for r in spec.regions:
        if r.name == surface:
            return r.on, (r.center[0] - r.size[0] / 2, r.center[1] - r.size[1] / 2,
                          r.center[0] + r.size[0] / 2, r.center[1] + r.size[1] / 2)
    for t in spec.tables:
        if t.name == surface:
            return t.name, (t.center[0] - t.size[0] / 2, t.center[1] - t.size[1] / 2,
                            t.center[0] + t.size[0] / 2, t.center[1] + t.size[1] / 2)
    raise KeyError(surface)


def on_problem(spec, box: str, x: float, y: float, z_bottom: float, yaw: float, surface: str
               ) -> str | None:
    """Why `(On box surface)` does not hold for the box at this pose (None: it holds)."""
    table, (x0, y0, x1, y1) = surface_rect(spec, surface)
    top = spec.support_top(table)
    if abs(z_bottom - top) > Z_TOL:
        what = "floats" if z_bottom > top else "is sunk"
        return f"{box} {what} {abs(z_bottom - top) * 1000:.0f} mm {'above' if z_bottom > top else 'into'} {table}"
    sx, sy, _ = spec.box(box).size
    s = Solid(box, x, y, yaw, sx / 2, sy / 2, 0.0, 0.0)
    for cx, cy in s.corners():
        if not (x0 - XY_TOL <= cx <= x1 + XY_TOL and y0 - XY_TOL <= cy <= y1 + XY_TOL):
            return f"{box} sticks out of {surface}"
    return None


def table_under(spec, x: float, y: float):
    """The table whose top lies under the point (x, y), or None."""
    for t in spec.tables:
        if abs(x - t.center[0]) <= t.size[0] / 2 and abs(y - t.center[1]) <= t.size[1] / 2:
            return t
    return None


def resting_problem(spec, box: str, x: float, y: float, z_bottom: float) -> str | None:
    """Why the box does not stand on a table top (floating, sunk, or over no table)."""
    t = table_under(spec, x, y)
    if t is None:
        return None if abs(z_bottom) <= Z_TOL else f"{box} is over no table"
    top = t.size[2]
    support = spec.box(box).on
    if support not in {t.name for t in spec.tables} and support != "floor":
        return None                  # it stands on an obstacle (a shelf), as the scene put it
    if abs(z_bottom - top) > Z_TOL:
        what = "floats" if z_bottom > top else "is sunk"
        return f"{box} {what} {abs(z_bottom - top) * 1000:.0f} mm {'above' if z_bottom > top else 'into'} its table"
    return None


def world_box_pose(world, box: str) -> tuple[float, float, float, float]:
    """(x, y, bottom z, yaw) of a box as it stands in a World."""
    m = world.object_matrix(box)
    sz = world.spec.box(box).size[2]
    yaw = math.atan2(m[1, 0], m[0, 0])
    return float(m[0, 3]), float(m[1, 3]), float(m[2, 3]) - sz / 2, yaw


def final_problems(spec, world) -> list[str]:
    """Every goal fact checked in the World's final state, and no box interpenetrating
    another (a box set down onto another, or into a wall)."""
    out = []
    held = world.held[0] if world.held else None
    for f in parse_goal(spec.goal):
        if f[0] == "holding":
            if held != f[1]:
                out.append(f"at the end the hand holds {held or 'nothing'}, the goal wants {f[1]}")
        else:
            if held == f[1]:
                out.append(f"{f[1]} is still in the hand, the goal wants it on {f[2]}")
                continue
            why = on_problem(spec, f[1], *world_box_pose(world, f[1]), f[2])
            if why:
                out.append(f"goal (On {f[1]} {f[2]}) does not hold: {why}")
    solids = []
    for b in spec.boxes:
        if b.name == held:
            continue
        x, y, z0, yaw = world_box_pose(world, b.name)
        why = resting_problem(spec, b.name, x, y, z0)
        if why:
            out.append(f"at the end {why}")
        solids.append(Solid(b.name, x, y, yaw, b.size[0] / 2, b.size[1] / 2, z0, z0 + b.size[2]))
    for i, a in enumerate(solids):
        for b in solids[i + 1:]:
            if penetration(a, b) > OVERLAP_TOL:
                out.append(f"{a.name} and {b.name} interpenetrate at the end")
    return out
