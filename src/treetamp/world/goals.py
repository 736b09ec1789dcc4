"""Scene goals: ground facts of the task's domain over scene objects, alone or in `(and ...)`.

Three predicates have a geometric meaning, checked in the replayed world: `(Holding B)`,
`(On B S)` (S a table's top or a region: an axis-aligned rectangle on a table top, world
coordinates, not a collision body; B rests on S's table, its bottom within 5 mm of the top,
its footprint inside S) and `(AtPose B p-B)` (B back at its initial pose, within 5 mm and
3 degrees). Any other fact (`(Cleaned B)`) is the task's: checked by replaying the plan's
symbolic effects. Pure geometry: the checks of a final state take box poses from a World
but import no simulator themselves.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from treetamp.world.geometry import Solid, penetration

_TOKEN = re.compile(r"\(|\)|[^\s()]+")
FORMS = "a fact such as (On box0 tray) or (and FACT ...)"
Z_TOL = 0.005          # m: a placed box rests on its table within this
XY_TOL = 0.001         # m: the footprint may stick out of a region this much (rounding)
OVERLAP_TOL = 0.002    # m: two boxes interpenetrate when deeper than this
POSE_TOL = 0.005       # m: (AtPose B p-B) holds within this of the initial position
YAW_TOL = math.radians(3.0)
GEOMETRIC = {"holding": 1, "on": 2, "atpose": 2}
_SHOWN = {"holding": "Holding", "on": "On", "atpose": "AtPose"}

GoalFact = tuple[str, ...]        # (predicate, arg, ...), the predicate lower-cased


class GoalError(ValueError):
    """What is wrong with a goal text, and where in it (a character offset)."""

    def __init__(self, message: str, offset: int = 0) -> None:
        super().__init__(message)
        self.offset = offset


def show(f: GoalFact) -> str:
    return "(" + " ".join((_SHOWN.get(f[0], f[0]),) + tuple(f[1:])) + ")"


def initial_pose_name(box: str) -> str:
    """The object the robot's problem gives a box's initial pose: `p-BOX`."""
    return f"p-{box}"


def parse_goal(text: str) -> tuple[GoalFact, ...]:
    """The goal's ground facts; GoalError (a ValueError) saying what is wrong and where."""
    toks = [(m.group(), m.start()) for m in _TOKEN.finditer(text)]

    def at(i: int) -> int:
        return toks[i][1] if i < len(toks) else len(text)

    def fact(start: int) -> tuple[GoalFact, int]:
        if start + 1 >= len(toks) or toks[start][0] != "(" or toks[start + 1][0] in "()":
            raise GoalError(f"expected {FORMS}, got {text.strip()!r}", at(start))
        end = start + 2
        while end < len(toks) and toks[end][0] not in "()":
            end += 1
        if end >= len(toks) or toks[end][0] != ")":
            raise GoalError(f"expected ')' closing the fact, in {text.strip()!r}", at(end))
        head = toks[start + 1][0].lower()
        if head in ("and", "or", "not", "exists", "forall", "imply"):
            raise GoalError(f"a scene goal is a conjunction of ground facts: {head!r} is "
                            "not supported here", at(start + 1))
        return (head,) + tuple(t for t, _ in toks[start + 2:end]), end + 1

    if len(toks) > 1 and toks[0][0] == "(" and toks[1][0].lower() == "and":
        facts, pos = [], 2
        while pos < len(toks) and toks[pos][0] != ")":
            f, pos = fact(pos)
            facts.append(f)
        if pos != len(toks) - 1 or not facts:
            raise GoalError(f"expected (and FACT ...) with at least one fact, got {text.strip()!r}",
                            at(min(pos, len(toks) - 1)))
        return tuple(facts)
    f, pos = fact(0)
    if pos != len(toks):
        raise GoalError(f"unexpected text after the goal fact in {text.strip()!r}", at(pos))
    return (f,)


def fact_offsets(text: str) -> list[int]:
    """Character offset of each fact of a goal (same order as parse_goal's)."""
    toks = [(m.group(), m.start()) for m in _TOKEN.finditer(text)]
    first = 2 if len(toks) > 1 and toks[0][0] == "(" and toks[1][0].lower() == "and" else 0
    return [off for i, (t, off) in enumerate(toks) if t == "(" and i >= first]


def scene_objects(spec) -> set[str]:
    """Every name a goal may use: boxes, their initial poses, tables, regions."""
    return ({b.name for b in spec.boxes} | {initial_pose_name(b.name) for b in spec.boxes}
            | {t.name for t in spec.tables} | {r.name for r in spec.regions})


def goal_problems(spec, predicates: dict[str, int] | None = None) -> list[tuple[int, str]]:
    """(character offset in the goal, message) for what is wrong with the scene's goal: its
    form, unknown predicates (given the task's `predicates`, name -> arity), wrong arity,
    unknown objects, facts that cannot hold together. Without `predicates` (a scene read
    before its task is known) only the geometric predicates' arities are checked."""
    try:
        facts = parse_goal(spec.goal)
    except GoalError as exc:
        return [(exc.offset, str(exc))]
    offsets = fact_offsets(spec.goal)
    boxes = {b.name for b in spec.boxes}
    surfaces = {t.name for t in spec.tables} | {r.name for r in spec.regions}
    objects = scene_objects(spec)
    arity = dict(GEOMETRIC)
    if predicates is not None:
        arity = {**{k: v for k, v in arity.items() if k in predicates}, **predicates}
    out: list[tuple[int, str]] = []
    good = []
    for f, off in zip(facts, offsets):
        shown = show(f)
        if f[0] not in arity:
            if predicates is not None:
                out.append((off, f"unknown predicate {f[0]!r} in goal {shown}; the task's domain "
                                 f"declares: {', '.join(sorted(arity))}"))
                continue
        elif len(f) - 1 != arity[f[0]]:
            out.append((off, f"{f[0]!r} takes {arity[f[0]]} argument(s), goal {shown} has {len(f) - 1}"))
            continue
        for a in f[1:]:
            if a not in objects:
                out.append((off, f"goal {shown} names unknown object {a!r} (boxes: "
                                 f"{', '.join(sorted(boxes)) or 'none'}; surfaces: "
                                 f"{', '.join(sorted(surfaces)) or 'none'})"))
                break
        else:
            why = _fact_problem(f, boxes, surfaces)
            if why:
                out.append((off, f"goal {shown}: {why}"))
            else:
                good.append(f)
    out += [(0, m) for m in contradictions(spec, good)]
    return out


def _fact_problem(f: GoalFact, boxes: set[str], surfaces: set[str]) -> str | None:
    if f[0] in GEOMETRIC and f[1] not in boxes:
        return f"{f[1]!r} is not a box"
    if f[0] == "on" and f[2] not in surfaces and f[2] not in boxes:
        return f"{f[2]!r} is not a table, region or box"
    if f[0] == "on" and f[1] == f[2]:
        return "a box cannot stand on itself"
    if f[0] == "atpose" and f[2] != initial_pose_name(f[1]):
        return f"the only pose a scene goal can name for {f[1]} is {initial_pose_name(f[1])}"
    return None


def contradictions(spec, facts) -> list[str]:
    """Goal facts that cannot all hold at the end: two boxes held, a box held and standing
    somewhere, a box on two surfaces that share no point."""
    out = []
    held = [f[1] for f in facts if f[0] == "holding"]
    if len(held) > 1:
        out.append(f"the hand holds one box; the goal wants {', '.join(held)}")
    standing: dict[str, list[GoalFact]] = {}
    for f in facts:
        if f[0] in ("on", "atpose") and len(f) == 3:
            standing.setdefault(f[1], []).append(f)
    for box, fs in standing.items():
        if box in held:
            out.append(f"the goal wants {box} both in the hand and standing ({' '.join(f[0] for f in fs)})")
        rects = []
        for f in fs:
            if f[0] == "on":
                try:
                    rects.append((f[2],) + surface_rect(spec, f[2]))
                except KeyError:
                    pass
        for i, (a, ta, ra) in enumerate(rects):
            for b, tb, rb in rects[i + 1:]:
                if ta != tb or not _overlap(ra, rb):
                    out.append(f"{box} cannot stand on both {a} and {b}")
    return out


def _overlap(a, b) -> bool:
    """Whether two (xmin, ymin, xmax, ymax) rectangles share interior; touching ones do not (a
    box cannot stand on both). Not geometry.rects_overlap: regions side by side touch exactly
    in a file's millimetre numbers, and its trigonometry would round that contact either way."""
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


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


def at_pose_problem(spec, box: str, pose: tuple[float, float, float, float]) -> str | None:
    """Why the box is not back at its initial pose (None: within 5 mm and 3 degrees)."""
    b = spec.box(box)
    x, y, z0, yaw = pose
    moved = math.dist((x, y, z0), (b.pose[0], b.pose[1], spec.bottom(b)))
    turn = abs(math.remainder(yaw - b.pose[2], 2 * math.pi))
    if moved > POSE_TOL or turn > YAW_TOL:
        return f"{box} is {moved * 1000:.0f} mm and {math.degrees(turn):.1f} deg from where it started"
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
    if support in {o.name for o in spec.obstacles}:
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


def on_box_problem(box: str, pose, below: str, below_solid: Solid) -> str | None:
    """Why `(On box below)` does not hold with below a box: box rests on below's top face
    (within 5 mm), its footprint inside it."""
    x, y, z0, yaw = pose
    if abs(z0 - below_solid.z1) > Z_TOL:
        what = "floats" if z0 > below_solid.z1 else "is sunk"
        return f"{box} {what} {abs(z0 - below_solid.z1) * 1000:.0f} mm {'above' if z0 > below_solid.z1 else 'into'} {below}"
    return None


def final_problems(spec, world) -> list[str]:
    """Every geometric goal fact (Holding, On, AtPose) checked in the World's final state,
    every box resting on a table top or on the top of the box under it (nothing floating
    or sunk), and no box interpenetrating another (set down onto another, or into a wall).
    The task's other facts are checked on the plan's symbolic effects (tasks/replay.py)."""
    out = []
    held = world.held[0] if world.held else None
    poses = {b.name: world_box_pose(world, b.name) for b in spec.boxes if b.name != held}
    solids = {n: Solid(n, x, y, yaw, spec.box(n).size[0] / 2, spec.box(n).size[1] / 2, z0,
                       z0 + spec.box(n).size[2]) for n, (x, y, z0, yaw) in poses.items()}
    for f in parse_goal(spec.goal):
        if f[0] not in GEOMETRIC:
            continue
        if f[0] == "holding":
            if held != f[1]:
                out.append(f"at the end the hand holds {held or 'nothing'}, the goal wants {f[1]}")
            continue
        if held == f[1] or (f[0] == "on" and held == f[2]):
            out.append(f"{held} is still in the hand, the goal wants {show(f)}")
            continue
        pose = poses[f[1]]
        if f[0] == "atpose":
            why = at_pose_problem(spec, f[1], pose)
        elif f[2] in solids:
            why = on_box_problem(f[1], pose, f[2], solids[f[2]])
            corners = solids[f[1]].corners()
            if why is None and not all(solids[f[2]].contains_xy(cx, cy, XY_TOL) for cx, cy in corners):
                why = f"{f[1]} sticks out of {f[2]}'s top"
        else:
            why = on_problem(spec, f[1], *pose, f[2])
        if why:
            out.append(f"goal {show(f)} does not hold: {why}")
    for name, (x, y, z0, _) in poses.items():
        under = [s for n, s in solids.items() if n != name and s.contains_xy(x, y) and abs(s.z1 - z0) <= Z_TOL]
        if under:
            continue                 # it rests on the box under its centre
        why = resting_problem(spec, name, x, y, z0)
        if why:
            out.append(f"at the end {why}")
    items = list(solids.values())
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            if penetration(a, b) > OVERLAP_TOL:
                out.append(f"{a.name} and {b.name} interpenetrate at the end")
    return out
