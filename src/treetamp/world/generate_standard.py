"""The field's standard problem types (Lagriffoul et al. 2018) as generated families:
sorting, clutter, distractors, nonmonotonic (issue 22; kitchen is generate_kitchen.py).

Generated like the families of generate.py (and dispatched from there): one numpy
default_rng(seed) draws everything in a fixed order, every value is `rounded`, and a scene
is rejection-sampled until it passes the file checks (scene_problems) AND the physics check
`physics_problems`, which asks the robot's own deterministic probes what the type is about:
the hand probe (PickStreams.grasp: a free-floating open hand at the grasp and pre-grasp;
what it hits closes that side for every base) and `feasible` (a free hand, a base in the
reach ring that hits nothing, and IK from it). Boxes are named box0..; what each one is
follows from its number (below, and `blockers_of`).

Layouts (table1 at the origin holds the boxes; the goal regions stand on other tables,
1.0-2.0 m of floor away beside a side of table1):
- sorting N (2-20 boxes): the boxes stand on table1 within 0.23 m of an edge (deeper ones
  often have no IK solution), axis-aligned with it, 8 cm apart (footprint to footprint).
  The region `red` lies on table2, `blue` on table3 (another side of table1); each is a
  strip along a long edge of its table, 1.3-1.6 times as long as a 2-row grid of its boxes
  needs. Goal: box2i On red, box2i+1 On blue.
  Check: every box graspable as the scene stands; each region holds its boxes (a grid witness).
- clutter N (3-18 objects, a multiple of 3): N/3 targets box3i near edges of table1 (their
  outward face 3-10 cm from it), each with two blockers 0.8-1.6 cm away: box3i+1 at its
  inward face, box3i+2 at one lateral face, each as long as the face it closes (7 cm at
  most), as tall as the target or up to 4 cm taller. Between them they take the place of
  the hand's body or fingers in every grasp (a blocker at a face closes the grasp from that
  face and, with its fingers, the grasps across it and the top grasp closing across it), so
  the target cannot be grasped until one moves; with the lateral one gone its outward face
  is free, with the inward one gone the other lateral face. Units keep 15 cm apart. Goal:
  every target On `tray1` (a square on table2 centred 0.12-0.25 m from an edge, 1.15-1.3
  times what a grid of the targets needs).
  Check: every direction of every target is closed, by its shape or by one of its own
  blockers (never by a static body or another unit); some blocker is graspable as the scene
  stands and, once it is gone, so is the target; the tray holds the targets.
- distractors N (3 targets among N = 1-50 boxes): targets box0-box2 within 0.25 m of an
  edge of table1, 12 cm clear of everything; the N others anywhere on table1 (two thirds)
  and table2, 2 cm apart, 10 cm clear of the tray. Goal: the targets On `tray1` on table2.
  Check: every target graspable as the scene stands; the tray holds them.
- nonmonotonic N (1-4 target/blocker pairs): target box2i is long (8-11 cm along the edge,
  4-6 cm across): its only grasps close the fingers across it, on its outward and inward
  faces. Its blocker box2i+1 stands 0.8-1.5 cm in front of its outward face, 1-4 cm from
  the table edge, 5-7 cm long (graspable from the edge), so the fingers of every grasp of
  the target hit it. Pairs keep 20 cm apart. Goal: the targets On `tray1` on table2 and each
  blocker `(AtPose box2i+1 p-box2i+1)`, back where it started.
  Check: as clutter (each target closed by its shape and its one blocker).
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world.generate import Builder, first_valid, rounded
from treetamp.world.generate_rearrange import PACK_GAP, edge_tray, wrap_yaw
from treetamp.world.geometry import Solid, planar_penetration
from treetamp.world.goals import initial_pose_name
from treetamp.world.scenario import Box, Region, SceneSpec, Table
from treetamp.world.standard_checks import physics_problems

# --size: (smallest, largest, step); without --size each scene draws from DEFAULT_SIZES
SIZES = {"sorting": (2, 20, 1), "clutter": (3, 18, 3), "distractors": (1, 50, 1), "nonmonotonic": (1, 4, 1)}
DEFAULT_SIZES = {"sorting": (4, 8), "clutter": (3, 6), "distractors": (5, 15), "nonmonotonic": (1, 2)}
WHAT = {"sorting": "boxes", "clutter": "objects (a third of them targets)",
        "distractors": "boxes besides the 3 targets", "nonmonotonic": "target/blocker pairs"}
N_TARGETS = 3            # distractors
UNIT_GAP = {"clutter": 0.15, "nonmonotonic": 0.2}


def size_problem(family: str, size: int) -> str | None:
    """Why `--size size` does not suit the family (None when it does)."""
    lo, hi, step = SIZES[family]
    if not lo <= size <= hi or size % step:
        every = f", a multiple of {step}" if step > 1 else ""
        return f"--size for {family} is {lo}..{hi}{every} ({WHAT[family]})"
    return None


def standard_scenes(family: str, count: int, seed: int, size: int | None = None) -> list[SceneSpec]:
    """`count` scenes of a standard family, `{family}-{seed}-{i:03d}`, or with a forced size
    `{family}{size}-{seed}-{i:03d}`; the same arguments give the same scenes."""
    if size is not None and size_problem(family, size):
        raise ValueError(size_problem(family, size))
    rng = np.random.default_rng(seed)
    prefix = family if size is None else f"{family}{size}"
    return [first_valid(lambda nm: one_standard(family, nm, rng, size), f"{prefix}-{seed}-{i:03d}", family)
            for i in range(count)]


def one_standard(family: str, name: str, rng: np.random.Generator, size: int | None = None
                 ) -> SceneSpec | None:
    """One try at a scene (generate.py's rejection loop calls it): None if it fails a check."""
    b = Builder(rng)
    lo, hi = DEFAULT_SIZES[family]
    step = SIZES[family][2]
    n = size if size is not None else lo + step * int(rng.integers((hi - lo) // step + 1))
    spec = {"sorting": _sorting, "clutter": _clutter, "distractors": _distractors,
            "nonmonotonic": _nonmonotonic}[family](b, name, n)
    if spec is None or physics_problems(spec):
        return None
    return spec


# ---------------------------------------------------------------- placing things

def _fp(item, pad: float = 0.0) -> Solid:
    return Solid(item.name, item.pose[0], item.pose[1], item.pose[2],
                 item.size[0] / 2 + pad, item.size[1] / 2 + pad, 0.0, 1.0)


def _clear(b: Builder, item: Box, gap: float, avoid=()) -> bool:
    """item lies on its table (5 mm in from the edges) and `gap` from every box there and
    from the `avoid` footprints. Planar only, so that 50 boxes stay cheap; the file checks
    of the whole scene run once at the end."""
    t = next(t for t in b.tables if t.name == item.on)
    hx, hy = t.size[0] / 2 - 0.005, t.size[1] / 2 - 0.005
    me = _fp(item)
    if any(abs(cx - t.center[0]) > hx or abs(cy - t.center[1]) > hy for cx, cy in me.corners()):
        return False
    others = [_fp(o) for o in b.boxes if o.on == item.on] + list(avoid)
    return all(planar_penetration(me, o) <= -gap for o in others)


def _beside(b: Builder, t1: Table, side: int, name: str, sx: float, sy: float) -> Table:
    """A table beside side 0 (+x), 1 (-x), 2 (+y) or 3 (-y) of t1, 1.0-2.0 m of floor away."""
    gap, h, off = b.u(1.0, 2.0), b.u(0.6, 0.9, 2), b.u(-0.3, 0.3)
    sign = 1 if side in (0, 2) else -1
    if side < 2:
        cx, cy = t1.center[0] + sign * (t1.size[0] / 2 + gap + sx / 2), t1.center[1] + off
    else:
        cx, cy = t1.center[0] + off, t1.center[1] + sign * (t1.size[1] / 2 + gap + sy / 2)
    return b.table(name, cx, cy, sx, sy, h)


def _at(name: str, on: str, x: float, y: float, ang: float, out: float, lat: float, yaw: float, size) -> Box:
    """A box at (out, lat) in the edge frame at (x, y, ang): out along the outward normal."""
    ux, uy = math.cos(ang), math.sin(ang)
    return Box(name, on, (rounded(x + ux * out - uy * lat), rounded(y + uy * out + ux * lat), wrap_yaw(yaw)),
               tuple(rounded(v) for v in size))


def _goal_tray(b: Builder, t: Table, boxes: list[Box], slack=(1.15, 1.3)) -> Region | None:
    """A square tray on t holding `boxes` (a grid witness fits with room to spare)."""
    cell = max(math.hypot(x.size[0], x.size[1]) for x in boxes) + 0.03
    side = rounded(min(0.45, math.sqrt(len(boxes)) * cell * b.u(*slack)))
    return edge_tray(b, t, side, side)


def _edge_boxes(b: Builder, t: Table, n: int, inset, gap: float, hrange=(0.08, 0.16)) -> bool:
    """n boxes box0.. within `inset` of an edge of t, axis-aligned with it, `gap` apart."""
    for i in range(n):
        for _ in range(60):
            x, y, ang = b.edge_frame(t, b.u(*inset))
            yaw = wrap_yaw(ang + int(b.rng.integers(4)) * math.pi / 2)
            box = Box(f"box{i}", t.name, (rounded(x), rounded(y), yaw), b.box_size(*hrange))
            if _clear(b, box, gap):
                b.boxes.append(box)
                break
        else:
            return False
    return True


# ---------------------------------------------------------------- sorting

def _strip(b: Builder, t: Table, name: str, m: int) -> Region | None:
    """A strip along a long edge of t holding m boxes in 2 rows, 1.3-1.6 times that long."""
    long_x = t.size[0] >= t.size[1]
    along, across = (t.size[0], t.size[1]) if long_x else (t.size[1], t.size[0])
    need = math.ceil(m / 2) * (0.065 + PACK_GAP) + 0.01
    length = rounded(min(along - 0.1, max(0.3, need * b.u(1.3, 1.6))))
    depth = b.u(0.2, 0.26)
    if length < need or depth + 0.05 > across:
        return None
    off = b.u(-(along - length) / 2 + 0.02, (along - length) / 2 - 0.02)
    inset = across / 2 - depth / 2 - b.u(0.02, 0.05)
    s = 1 if b.rng.uniform() < 0.5 else -1
    cx, cy = (off, s * inset) if long_x else (s * inset, off)
    size = (length, depth) if long_x else (depth, length)
    return Region(name, t.name, (rounded(t.center[0] + cx), rounded(t.center[1] + cy)),
                  (rounded(size[0]), rounded(size[1])))


def _sorting(b: Builder, name: str, n: int) -> SceneSpec | None:
    big = n > 10
    t1 = b.table("table1", 0.0, 0.0, b.u(1.4, 1.8, 2) if big else b.u(1.0, 1.6, 2),
                 b.u(0.9, 1.1, 2) if big else b.u(0.7, 1.0, 2), b.u(0.6, 0.9, 2))
    if not _edge_boxes(b, t1, n, (0.07, 0.23), 0.08):
        return None
    sides = [0, 1, 2, 3]
    b.rng.shuffle(sides)
    for k, colour in enumerate(("red", "blue")):
        t = _beside(b, t1, sides[k], f"table{k + 2}", b.u(0.9, 1.3, 2), b.u(0.6, 0.8, 2))
        region = _strip(b, t, colour, (n + 1 - k) // 2)
        if region is None:
            return None
        b.regions.append(region)
    b.goal = "(and " + " ".join(f"(On box{i} {('red', 'blue')[i % 2]})" for i in range(n)) + ")"
    return b.robot_start(name, "sorting")


# ---------------------------------------------------------------- clutter

def _clutter_unit(b: Builder, t: Table, i: int) -> list[Box] | None:
    """Target box{3i} near an edge with blockers box{3i+1} (inward) and box{3i+2} (beside)."""
    size = b.box_size(0.1, 0.16)
    k = int(b.rng.integers(4))
    ext_out, ext_lat = (size[0] / 2, size[1] / 2) if k % 2 == 0 else (size[1] / 2, size[0] / 2)
    h = size[2]
    th_in, th_lat = b.u(0.03, 0.05), b.u(0.03, 0.05)
    g_in, g_lat = b.u(0.008, 0.016), b.u(0.008, 0.016)
    len_in = rounded(min(0.07, 2 * ext_lat + b.u(0.0, 0.01)))
    len_lat = rounded(min(0.07, 2 * ext_out + b.u(0.0, 0.01)))
    s = 1 if b.rng.uniform() < 0.5 else -1
    x, y, ang = b.edge_frame(t, ext_out + b.u(0.03, 0.1))
    target = _at(f"box{3 * i}", t.name, x, y, ang, 0.0, 0.0, ang + k * math.pi / 2, size)
    inward = _at(f"box{3 * i + 1}", t.name, x, y, ang, -(ext_out + g_in + th_in / 2), 0.0, ang,
                 (th_in, len_in, min(0.2, h + b.u(0.0, 0.04))))
    beside = _at(f"box{3 * i + 2}", t.name, x, y, ang, 0.0, s * (ext_lat + g_lat + th_lat / 2), ang,
                 (len_lat, th_lat, min(0.2, h + b.u(0.0, 0.04))))
    unit = [target, inward, beside]
    if not all(_clear(b, u, UNIT_GAP["clutter"]) for u in unit):
        return None
    if any(planar_penetration(_fp(p), _fp(q)) > -0.005 for p, q in ((target, inward), (target, beside),
                                                                     (inward, beside))):
        return None
    return unit


def _clutter(b: Builder, name: str, n: int) -> SceneSpec | None:
    n_t = n // 3
    t1 = b.table("table1", 0.0, 0.0, b.u(1.2, 1.8, 2), b.u(0.8, 1.2, 2), b.u(0.6, 0.9, 2))
    for i in range(n_t):
        for _ in range(40):
            unit = _clutter_unit(b, t1, i)
            if unit is not None:
                b.boxes += unit
                break
        else:
            return None
    return _to_tray(b, name, "clutter", [b.boxes[3 * i] for i in range(n_t)])


def _to_tray(b: Builder, name: str, family: str, targets: list[Box], extra: str = "") -> SceneSpec | None:
    t2 = _beside(b, b.tables[0], int(b.rng.integers(4)), "table2", b.u(0.7, 1.1, 2), b.u(0.6, 1.0, 2))
    tray = _goal_tray(b, t2, targets)
    if tray is None:
        return None
    b.regions.append(tray)
    b.goal = "(and " + " ".join(f"(On {x.name} tray1)" for x in targets) + extra + ")"
    return b.robot_start(name, family)


# ---------------------------------------------------------------- distractors

def _distractors(b: Builder, name: str, n: int) -> SceneSpec | None:
    t1 = b.table("table1", 0.0, 0.0, b.u(1.2, 1.8, 2), b.u(0.8, 1.2, 2), b.u(0.6, 0.9, 2))
    if not _edge_boxes(b, t1, N_TARGETS, (0.08, 0.25), 0.12, hrange=(0.1, 0.18)):
        return None
    t2 = _beside(b, t1, int(b.rng.integers(4)), "table2", b.u(1.0, 1.4, 2), b.u(0.7, 1.0, 2))
    tray = _goal_tray(b, t2, b.boxes[:N_TARGETS])
    if tray is None:
        return None
    b.regions.append(tray)
    keep = [_fp(x, 0.12) for x in b.boxes[:N_TARGETS]]
    tray_keep = Solid("tray", tray.center[0], tray.center[1], 0.0, tray.size[0] / 2 + 0.1,
                      tray.size[1] / 2 + 0.1, 0.0, 1.0)
    on_t1 = math.ceil(2 * n / 3)
    for i in range(N_TARGETS, N_TARGETS + n):
        t = t1 if i < N_TARGETS + on_t1 else t2
        for _ in range(80):
            hx, hy = t.size[0] / 2 - 0.04, t.size[1] / 2 - 0.04
            box = Box(f"box{i}", t.name, (b.u(t.center[0] - hx, t.center[0] + hx),
                                          b.u(t.center[1] - hy, t.center[1] + hy), b.u(-math.pi, math.pi)),
                      b.box_size())
            if _clear(b, box, 0.02, keep if t is t1 else [tray_keep]):
                b.boxes.append(box)
                break
        else:
            return None
    b.goal = "(and " + " ".join(f"(On box{i} tray1)" for i in range(N_TARGETS)) + ")"
    return b.robot_start(name, "distractors")


# ---------------------------------------------------------------- nonmonotonic

def _nonmonotonic(b: Builder, name: str, n: int) -> SceneSpec | None:
    t1 = b.table("table1", 0.0, 0.0, b.u(1.2, 1.8, 2), b.u(0.8, 1.1, 2), b.u(0.6, 0.9, 2))
    for i in range(n):
        for _ in range(40):
            across, along, h = b.u(0.04, 0.06), b.u(0.08, 0.11), b.u(0.1, 0.16)
            th, gap, margin = b.u(0.03, 0.05), b.u(0.008, 0.015), b.u(0.01, 0.04)
            blk = (th, b.u(0.05, 0.07), b.u(max(0.08, h - 0.02), min(0.2, h + 0.03)))
            x, y, ang = b.edge_frame(t1, margin + th + gap + across / 2)
            flip = int(b.rng.integers(2)) * math.pi
            target = _at(f"box{2 * i}", t1.name, x, y, ang, 0.0, 0.0, ang + flip, (across, along, h))
            blocker = _at(f"box{2 * i + 1}", t1.name, x, y, ang, across / 2 + gap + th / 2, 0.0, ang, blk)
            if (_clear(b, target, UNIT_GAP["nonmonotonic"]) and _clear(b, blocker, UNIT_GAP["nonmonotonic"])
                    and planar_penetration(_fp(target), _fp(blocker)) <= -0.005):
                b.boxes += [target, blocker]
                break
        else:
            return None
    back = "".join(f" (AtPose box{2 * i + 1} {initial_pose_name(f'box{2 * i + 1}')})" for i in range(n))
    return _to_tray(b, name, "nonmonotonic", [b.boxes[2 * i] for i in range(n)], back)
