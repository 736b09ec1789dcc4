"""Rearrangement scene families of DESIGN §1/§11: place, rearrange, packing.

Generated like the families of generate.py (and dispatched from there): one numpy
default_rng(seed) draws everything in a fixed order, every value is rounded with `rounded`,
and a scene is rejection-sampled until scene_problems(spec, {}) is empty. The same
(family, count, seed) gives the same YAML text.

Hand geometry the constructions rely on (streams/grasps.py): a side grasp puts the tool
point 2 cm inside a face, 4.5 cm above the support; the hand body then spans 2-8.5 cm
out from the face and 21 cm across it, the open fingers reach ~5 cm (with clearance 7 cm)
from the grasp axis; the pre-grasp backs off 10 cm more. A top grasp puts the hand body
2-8.5 cm above the box top, 21 cm wide along the finger axis.

Solvable by construction:
- place: table1 as in `open` (box0 within 0.25 m of an edge, nothing within 12 cm of
  it, so its face towards that edge is free) with 0-3 other boxes; table2 stands 1.0-2.0 m
  of floor away (a base-sized passage) beside one side of table1; the empty region tray1
  (0.18-0.3 m, square-ish) has its centre 0.12-0.25 m from one edge of table2, so a base
  standing at that edge reaches all of it. Goal (On box0 tray1).
- rearrange: box0 stands near an edge of table1 in a pocket. Static 2 cm walls close
  its inward face (1.2-3 cm away) and its left and right faces (beyond the open fingers of
  a grasp from the front: 8-9.5 cm from its axis, so they never hinder that grasp); they
  stop 5 mm behind box0's front face. +z is closed in half the scenes by a shelf (a post
  behind, which then is the inward wall, carrying a slab over box0 only, its front end
  3 mm past box0's front face), else by the walls standing 6-10 cm taller than box0 (the
  21 cm hand body above box0 hits them). The front face is closed by movable blockers,
  box1 (and box2), 1-3 cm in front of it: one box centred (60%), two side by side with
  room for each one's fingers between them (20%), or two one behind the other (20%);
  their footprints overlap the hand body of any grasp of box0 from the front. Each
  blocker keeps its front face and its top free (the slab ends before it); from the
  front, after the one before it is gone, it is graspable (nothing within the hand's
  reach there: the walls end behind box0, the table edge is 1-4 cm ahead). A 25 cm x 25 cm
  square within 0.35 m of an edge (its centre 0.13-0.2 m in) is kept empty to set the
  blockers down; 0-3 other boxes keep 25 cm from the pocket and 5 cm from that square.
  Once box1 (box2) are moved, box0 is graspable from the front as in `blocked`.
  Goal (Holding box0).
- packing: 3-5 boxes box0.. on table1, each within 0.25 m of an edge, axis-aligned with
  it, and 12 cm (footprint to footprint) from every other: every face of every box is
  free. table2 as in place; tray1 is a square of side sqrt(n) * (largest footprint
  diagonal + 3 cm) (x 1.0-1.06), 0.15-0.29 m; `packing_layout` gives a witness grid that
  puts all n boxes into it, axis-aligned, 2 cm or more apart. Goal (and (On boxI tray1) ...).
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world.geometry import Solid, planar_penetration
from treetamp.world.generate import Builder, first_valid, rounded, target_box
from treetamp.world.scenario import Box, Obstacle, Region, SceneSpec, Table

PARK = 0.25              # m: side of the square kept free for the blockers
POCKET_CLEAR = 0.25      # m: other boxes keep this far from the pocket
PACK_GAP = 0.02          # m between boxes in the witness layout of a tray


def _footprint(item, pad: float = 0.0) -> Solid:
    return Solid(item.name, item.pose[0], item.pose[1], item.pose[2],
                 item.size[0] / 2 + pad, item.size[1] / 2 + pad, 0.0, 1.0)


def wrap_yaw(a: float) -> float:
    return rounded(math.atan2(math.sin(a), math.cos(a)))


def second_table(b: Builder, t1: Table) -> Table:
    """table2 beside one side of table1 with 1.0-2.0 m of floor between them."""
    side = int(b.rng.integers(4))
    gap = b.u(1.0, 2.0)
    sx, sy, h = b.u(0.6, 1.0, 2), b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2)
    off = b.u(-0.3, 0.3)
    sign = 1 if side in (0, 2) else -1
    if side < 2:
        cx, cy = t1.center[0] + sign * (t1.size[0] / 2 + gap + sx / 2), t1.center[1] + off
    else:
        cx, cy = t1.center[0] + off, t1.center[1] + sign * (t1.size[1] / 2 + gap + sy / 2)
    return b.table("table2", cx, cy, sx, sy, h)


def edge_tray(b: Builder, t: Table, sx: float, sy: float, name: str = "tray1") -> Region | None:
    """An axis-aligned region whose centre is 0.12-0.25 m from a random edge of t."""
    side = int(b.rng.integers(4))
    depth, width = (sx, sy) if side % 2 == 0 else (sy, sx)
    half_out, half_along = (t.size[0] / 2, t.size[1] / 2) if side % 2 == 0 else (t.size[1] / 2, t.size[0] / 2)
    lo = max(0.12, depth / 2 + 0.01)
    inset = b.u(lo, max(lo, 0.25))
    lim = half_along - width / 2 - 0.01
    along = b.u(-lim, lim) if lim > 0 else 0.0
    if lim < 0 or inset + depth / 2 > 2 * half_out:
        return None
    ang = (0.0, math.pi / 2, math.pi, -math.pi / 2)[side]
    ux, uy = round(math.cos(ang)), round(math.sin(ang))
    d = half_out - inset
    cx, cy = t.center[0] + ux * d - uy * along, t.center[1] + uy * d + ux * along
    return Region(name, t.name, (rounded(cx), rounded(cy)), (rounded(sx), rounded(sy)))


# ---------------------------------------------------------------- place

def _place(b: Builder, name: str) -> SceneSpec | None:
    t1 = b.table("table1", 0.0, 0.0, b.u(0.9, 1.6, 2), b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2))
    _, x, y, _ = target_box(b, t1, (0.08, 0.25))
    b.random_boxes(t1, int(b.rng.integers(0, 4)), 1, (x, y, 0.12))
    t2 = second_table(b, t1)
    sx = b.u(0.18, 0.3)
    sy = rounded(min(0.3, max(0.18, sx + b.u(-0.03, 0.03))))
    tray = edge_tray(b, t2, sx, sy)
    if tray is None:
        return None
    b.regions.append(tray)
    b.goal = "(On box0 tray1)"
    return b.robot_start(name, "place")


# ---------------------------------------------------------------- packing

def packing_layout(spec: SceneSpec, region: str = "tray1") -> list[tuple[str, float, float, float]] | None:
    """A witness that the goal's boxes fit into the region: (box, x, y, yaw 0) on a grid
    of ceil(sqrt(n)) columns, PACK_GAP or more between neighbours; None if they do not fit."""
    from treetamp.world.goals import parse_goal

    names = [f[1] for f in parse_goal(spec.goal) if f[0] == "on" and f[2] == region]
    g = next(r for r in spec.regions if r.name == region)
    n = len(names)
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    wx = max(spec.box(k).size[0] for k in names)
    wy = max(spec.box(k).size[1] for k in names)
    margin = 0.003
    out = []
    pitch = []
    for count, w, span in ((cols, wx, g.size[0]), (rows, wy, g.size[1])):
        free = span - 2 * margin - count * w
        step = w + (free / (count - 1) if count > 1 else 0.0)
        if free < 0 or (count > 1 and step - w < PACK_GAP):
            return None
        pitch.append(step)
    x0 = g.center[0] - g.size[0] / 2 + margin + wx / 2
    y0 = g.center[1] - g.size[1] / 2 + margin + wy / 2
    for i, k in enumerate(names):
        out.append((k, x0 + (i % cols) * pitch[0], y0 + (i // cols) * pitch[1], 0.0))
    return out


def _packing(b: Builder, name: str, n_boxes: int | None) -> SceneSpec | None:
    n = int(b.rng.integers(3, 6))
    n = n_boxes if n_boxes is not None else n
    t1 = b.table("table1", 0.0, 0.0, b.u(0.9, 1.6, 2), b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2))
    for i in range(n):
        for _ in range(60):
            x, y, ang = b.edge_frame(t1, b.u(0.08, 0.25))
            yaw = wrap_yaw(ang + int(b.rng.integers(4)) * math.pi / 2)
            box = Box(f"box{i}", t1.name, (rounded(x), rounded(y), yaw), b.box_size())
            if b.fits(box, 0.12):
                b.boxes.append(box)
                break
        else:
            return None
    t2 = second_table(b, t1)
    cell = max(math.hypot(bx.size[0], bx.size[1]) for bx in b.boxes) + 0.03
    side = rounded(math.sqrt(n) * cell * b.u(1.0, 1.06))
    tray = edge_tray(b, t2, side, side)
    if tray is None:
        return None
    b.regions.append(tray)
    b.goal = "(and " + " ".join(f"(On box{i} tray1)" for i in range(n)) + ")"
    spec = b.robot_start(name, "packing")
    if spec is None or packing_layout(spec) is None:
        return None
    return spec


def packing_scenes(count: int, seed: int, n_boxes: int | None = None) -> list[SceneSpec]:
    """Packing scenes with exactly n_boxes boxes (3-5 drawn per scene when None), for
    benchmarks; named packing{n}-{seed}-{i:03d} when n is forced, family `packing`."""
    if n_boxes is not None and not 1 <= n_boxes <= 9:
        raise ValueError("n_boxes must be 1..9")
    rng = np.random.default_rng(seed)
    prefix = "packing" if n_boxes is None else f"packing{n_boxes}"
    return [first_valid(lambda name: _packing(Builder(rng), name, n_boxes), f"{prefix}-{seed}-{i:03d}",
                        "packing") for i in range(count)]


# ---------------------------------------------------------------- rearrange

def _frame_item(cls, name, on, x, y, ang, out, lat, yaw, size):
    """An item at (out, lat) in the edge frame at (x, y, ang): out along the outward normal."""
    ux, uy = math.cos(ang), math.sin(ang)
    cx, cy = x + ux * out - uy * lat, y + uy * out + ux * lat
    return cls(name, on, (rounded(cx), rounded(cy), wrap_yaw(yaw)), tuple(rounded(v) for v in size))


def _pocket(b: Builder, t: Table) -> tuple[list, float, float, float] | None:
    """box0 near an edge, walls (and a shelf) round it, blockers in front. Returns the
    pocket's items (for keeping clear) and the edge frame, or None if something does not fit."""
    rng = b.rng
    size = b.box_size(0.1, 0.18)
    k = int(rng.integers(4))
    ext_out, ext_lat = (size[0] / 2, size[1] / 2) if k % 2 == 0 else (size[1] / 2, size[0] / 2)
    mode = ("one", "one", "one", "side", "row")[int(rng.integers(5))]
    fronts = [b.box_size() for _ in range(1 if mode == "one" else 2)]
    gaps = [b.u(0.01, 0.03) for _ in fronts]
    margin = b.u(0.01, 0.04)
    if mode == "side":
        # Side by side, their front faces in one plane: one sticking out farther than the
        # other would be in the way of the other's hand (its body 2-8.5 cm out).
        fronts[1] = (fronts[0][0],) + fronts[1][1:]
        gaps[1] = gaps[0]
    # the blockers are axis-aligned with the frame: their x along the outward normal
    stack = gaps[0] + fronts[0][0] if mode != "row" else sum(gaps) + fronts[0][0] + fronts[1][0]
    inset = ext_out + stack + margin
    x, y, ang = b.edge_frame(t, inset)
    target = _frame_item(Box, "box0", t.name, x, y, ang, 0.0, 0.0, ang + k * math.pi / 2, size)
    b.boxes.append(target)
    items: list = [target]
    shelf = rng.uniform() < 0.5
    post_h = rounded(size[2] + b.u(0.04, 0.07))
    # inward wall (or the shelf's post)
    g_in = b.u(0.012, 0.03)
    d_in = ext_out + g_in + 0.01
    if shelf:
        inward = _frame_item(Obstacle, "shelf_post", t.name, x, y, ang, -d_in, 0.0, ang, (0.02, 0.2, post_h))
    else:
        inward = _frame_item(Obstacle, "wall0", t.name, x, y, ang, -d_in, 0.0, ang,
                             (0.02, b.u(0.15, 0.25), size[2] + b.u(0.06, 0.1)))
    walls = [inward]
    for i, s in enumerate((1, -1)):         # left, right: beyond the fingers of a front grasp
        gap = rounded(max(0.012, 0.07 - ext_lat) + b.u(0.01, 0.025))
        h = b.u(0.1, post_h - 0.01) if shelf else b.u(size[2] + 0.06, size[2] + 0.1)
        length = 2 * ext_out
        walls.append(_frame_item(Obstacle, f"wall{i + 1}", t.name, x, y, ang, -0.005, s * (ext_lat + gap + 0.01),
                                 ang + s * math.pi / 2, (0.02, length, h)))
    for w in walls:
        if not b.fits(w, 0.0):
            return None
        b.obstacles.append(w)
    items += walls
    if shelf:
        half = d_in + ext_out + 0.003
        slab = Obstacle("shelf", "shelf_post", (inward.pose[0], inward.pose[1], wrap_yaw(ang)),
                        (rounded(2 * half), 0.2, 0.02))
        if not b.fits(slab, 0.0):
            return None
        b.obstacles.append(slab)
        items.append(slab)
    # blockers, named box1 (box2)
    for i, (bs, g) in enumerate(zip(fronts, gaps)):
        out = ext_out + g + bs[0] / 2
        lat = 0.0
        if mode == "row" and i == 1:
            out = ext_out + gaps[0] + fronts[0][0] + g + bs[0] / 2
        if mode == "side":
            # room for each one's open fingers between the two
            sep = max(0.012, 0.07 - fronts[0][1] / 2, 0.07 - fronts[1][1] / 2) + 0.01
            lat = (sep / 2 + bs[1] / 2) * (1 if i == 0 else -1)
        blk = _frame_item(Box, f"box{i + 1}", t.name, x, y, ang, out, lat, ang, bs)
        if not b.fits(blk, 0.0):
            return None
        b.boxes.append(blk)
        items.append(blk)
    return items, x, y, ang


def _parking(b: Builder, t: Table, items) -> Solid | None:
    """A PARK x PARK square within 0.35 m of an edge of t, clear of the pocket."""
    half = PARK / 2
    for _ in range(30):
        x, y, _ = b.edge_frame(t, b.u(0.13, 0.2))
        sq = Solid("park", x, y, 0.0, half, half, 0.0, 1.0)
        inside = all(abs(cx - t.center[0]) <= t.size[0] / 2 and abs(cy - t.center[1]) <= t.size[1] / 2
                     for cx, cy in sq.corners())
        if inside and all(planar_penetration(sq, _footprint(it)) < -0.02 for it in items):
            return sq
    return None


def _rearrange(b: Builder, name: str) -> SceneSpec | None:
    t = b.table("table1", 0.0, 0.0, b.u(0.9, 1.6, 2), b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2))
    pocket = _pocket(b, t)
    if pocket is None:
        return None
    items = pocket[0]
    park = _parking(b, t, items)
    if park is None:
        return None
    n, placed = int(b.rng.integers(0, 4)), 0
    for _ in range(40 * n):
        if placed == n:
            break
        size = b.box_size()
        hx, hy = t.size[0] / 2 - 0.06, t.size[1] / 2 - 0.06
        box = Box(f"box{len(b.boxes)}", t.name, (b.u(-hx, hx), b.u(-hy, hy), b.u(-math.pi, math.pi)), size)
        fp = _footprint(box)
        if planar_penetration(fp, park) > -0.05:
            continue
        if any(planar_penetration(fp, _footprint(it)) > -POCKET_CLEAR for it in items):
            continue
        if b.fits(box, 0.02):
            b.boxes.append(box)
            placed += 1
    return b.robot_start(name, "rearrange")


def one_rearrange(family: str, name: str, rng: np.random.Generator) -> SceneSpec | None:
    """One try at a scene of a rearrangement family (generate.py's rejection loop calls it)."""
    b = Builder(rng)
    if family == "place":
        return _place(b, name)
    if family == "packing":
        return _packing(b, name, None)
    if family == "rearrange":
        return _rearrange(b, name)
    raise ValueError(family)
