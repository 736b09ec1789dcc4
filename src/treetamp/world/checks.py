"""Geometric sanity of a scene: supports exist, nothing floats, sinks, overlaps or hangs off.

Returns problems as (field path, message); scenario.py turns the path into a line and
column. Shared by file loading and the generators so that a generated scene is valid by
the same rules as a hand-written one.
"""
from __future__ import annotations

import math

from treetamp.world.geometry import Solid, penetration
from treetamp.world.goals import XY_TOL, goal_problems, parse_goal, region_problems, surface_rect
from treetamp.world.robot import BASE_SIZE
from treetamp.world.scenario import SceneSpec

TOL = 1e-3            # 1 mm: what rounding to mm in files may cost
ROBOT_HEIGHT = 1.25   # the tucked arm stays below this, inside the footprint's outline

Problem = tuple[tuple, str]


def solids(spec: SceneSpec) -> dict[str, tuple[tuple, Solid]]:
    """Every table, obstacle and box as a Solid, keyed by name, with its field path.

    Items on unknown supports are skipped (reported separately)."""
    out: dict[str, tuple[tuple, Solid]] = {}
    for i, t in enumerate(spec.tables):
        out[t.name] = (("tables", i), Solid(t.name, t.center[0], t.center[1], 0.0,
                                           t.size[0] / 2, t.size[1] / 2, 0.0, t.size[2]))
    for key, seq in (("obstacles", spec.obstacles), ("boxes", spec.boxes)):
        for i, o in enumerate(seq):
            try:
                z0 = spec.support_top(o.on)
            except (KeyError, RecursionError):
                continue
            out[o.name] = ((key, i), Solid(o.name, o.pose[0], o.pose[1], o.pose[2],
                                           o.size[0] / 2, o.size[1] / 2, z0, z0 + o.size[2]))
    return out


def robot_solid(spec: SceneSpec) -> Solid:
    x, y, yaw = spec.robot_base
    return Solid("robot", x, y, yaw, BASE_SIZE[0] / 2, BASE_SIZE[1] / 2, 0.0, ROBOT_HEIGHT)


def _support_loop(item, by_name: dict) -> str | None:
    """The name where following `on` from item comes back round (None: it reaches the ground)."""
    chain, cur = {item.name}, item.on
    while cur in by_name:
        if cur in chain:
            return cur
        chain.add(cur)
        cur = by_name[cur].on
    return None


def _support_problems(spec: SceneSpec) -> list[Problem]:
    problems: list[Problem] = []
    tables = {t.name for t in spec.tables}
    obstacles = {o.name: o for o in spec.obstacles}
    boxes = {b.name for b in spec.boxes}
    seen: set[str] = set()
    for key, seq in (("tables", spec.tables), ("obstacles", spec.obstacles), ("boxes", spec.boxes)):
        for i, o in enumerate(seq):
            if o.name == "floor":
                problems.append(((key, i, "name"), "'floor' is reserved for the floor"))
            elif o.name in seen:
                problems.append(((key, i, "name"), f"duplicate name {o.name!r}"))
            seen.add(o.name)
    known = ["floor"] + sorted(tables) + sorted(obstacles)
    for key, seq in (("obstacles", spec.obstacles), ("boxes", spec.boxes)):
        for i, o in enumerate(seq):
            if o.on in boxes and key == "obstacles":
                problems.append(((key, i, "on"), f"{o.name} is on box {o.on!r}: boxes move, an "
                                 "obstacle stands on the floor, a table or another obstacle"))
            elif o.on != "floor" and o.on not in tables and o.on not in obstacles and o.on not in boxes:
                problems.append(((key, i, "on"), f"unknown support {o.on!r} for {o.name} "
                                 f"(known: {', '.join(known + sorted(boxes))})"))
            elif key == "boxes" and o.on in boxes:
                loop = _support_loop(o, {b.name: b for b in spec.boxes})     # a stack on itself
                if loop:
                    problems.append(((key, i, "on"), f"box {o.name} stands on itself through {loop}"))
            elif key == "obstacles":
                loop = _support_loop(o, obstacles)
                if loop:
                    problems.append(((key, i, "on"), f"obstacle {o.name} supports itself through {loop}"))
    for i, field_, message in region_problems(spec):
        problems.append((("regions", i, field_), message))
    problems += [(("goal", off), m) for off, m in goal_problems(spec)]
    return problems


def scene_problems(spec: SceneSpec, explicit_z: dict[tuple, float]) -> list[Problem]:
    problems = _support_problems(spec)
    if problems:
        return problems          # heights are undefined without valid supports
    sol = solids(spec)
    for key, seq in (("obstacles", spec.obstacles), ("boxes", spec.boxes)):
        for i, o in enumerate(seq):
            top = spec.support_top(o.on)
            z = explicit_z.get((key, i))
            if z is not None and z > top + TOL:
                problems.append(((key, i, "z"), f"{o.name} floats {z - top:.3f} m above {o.on} "
                                 f"(its top is at {top:.3f} m)"))
            elif z is not None and z < top - TOL:
                problems.append(((key, i, "z"), f"{o.name} is sunk {top - z:.3f} m into {o.on} "
                                 f"(its top is at {top:.3f} m)"))
            if o.on == "floor":
                continue
            me = sol[o.name][1]
            sup = sol[o.on][1]
            if o.on in sol and o.on not in {t.name for t in spec.tables}:
                # A slab on a post may overhang (a shelf), a box on a box too; the centre
                # must be over what it stands on.
                if not sup.contains_xy(me.x, me.y, TOL):
                    problems.append(((key, i, "pose"), f"{o.name} is off its support {o.on} "
                                     "(its centre is not above it)"))
                continue
            off = [c for c in me.corners() if not sup.contains_xy(c[0], c[1], TOL)]
            if off:
                problems.append(((key, i, "pose"), f"{o.name} is off its support {o.on} "
                                 f"(corner at ({off[0][0]:.3f}, {off[0][1]:.3f}) is outside it)"))
    items = list(sol.items())
    for a in range(len(items)):
        for b in range(a + 1, len(items)):
            (na, (pa, sa)), (nb, (pb, sb)) = items[a], items[b]
            depth = penetration(sa, sb)
            if depth > TOL:
                later = pb if pb[0] != "tables" else pa
                kind = {"tables": "table", "obstacles": "obstacle", "boxes": "box"}
                problems.append(((*later, "pose" if later[0] != "tables" else "center"),
                                 f"{kind[pa[0]]} {na} and {kind[pb[0]]} {nb} interpenetrate "
                                 f"(by {depth:.3f} m)"))
    robot = robot_solid(spec)
    for name, (_, s) in sol.items():
        depth = penetration(robot, s)
        if depth > TOL:
            problems.append((("robot", "base"), f"robot start is inside {name} (footprint "
                             f"overlaps it by {depth:.3f} m)"))
            break
    if not all(math.isfinite(v) for v in spec.robot_base):
        problems.append((("robot", "base"), "robot base must be finite"))
    return problems + fit_problems(spec)


def footprint_fits(p: float, q: float, a: float, b: float) -> bool:
    """Whether a p x q rectangle fits inside an a x b one at some rotation (Carver's
    condition: a long thin box may fit only across the diagonal)."""
    p, q = max(p, q), min(p, q)
    a, b = max(a, b), min(a, b)
    if q > b:
        return False
    if p <= a:
        return True
    d = p * p + q * q
    return b >= (2 * p * q * a + (p * p - q * q) * math.sqrt(d - a * a)) / d


def fit_problems(spec: SceneSpec) -> list[Problem]:
    """Goals `(On B S)` that no pose can make true: B's footprint fits S at no yaw (S grown
    by the goal check's tolerance). Without this the search spends its whole budget."""
    paths = {r.name: ("regions", i, "size") for i, r in enumerate(spec.regions)}
    paths.update({t.name: ("tables", i, "size") for i, t in enumerate(spec.tables)})
    boxes = {b.name: b for b in spec.boxes}
    out: list[Problem] = []
    for f in parse_goal(spec.goal):
        if f[0] != "on" or len(f) != 3 or f[1] not in boxes or f[2] not in paths:
            continue
        _, (x0, y0, x1, y1) = surface_rect(spec, f[2])
        sx, sy, _ = boxes[f[1]].size
        if not footprint_fits(sx, sy, x1 - x0 + 2 * XY_TOL, y1 - y0 + 2 * XY_TOL):
            kind = "region" if paths[f[2]][0] == "regions" else "table"
            out.append((paths[f[2]], f"{kind} {f[2]} ({x1 - x0:.3f} x {y1 - y0:.3f} m) is too small for "
                                     f"{f[1]} ({sx:.3f} x {sy:.3f} m) at any yaw, and the goal wants "
                                     f"({' '.join(f)})"))
    return out
