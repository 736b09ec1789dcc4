"""Random scene families of DESIGN §1: open, blocked, unreachable, cluttered; and the
rearrangement families of DESIGN §1/§11 (place, rearrange, packing), built in
generate_rearrange.py on the same Builder.

Deterministic: one numpy default_rng(seed) draws everything in a fixed order, and every
value is rounded (mm, mrad) before it is used, so the YAML text is the same on every
machine. Each scene is rejection-sampled until it passes the same checks as a file.

Layout, per family:
- open: one table; the target within 0.25 m of an edge, nothing within 12 cm of it.
- blocked: target near an edge; 2-3 of its faces (inward, left, right) closed by a
  neighbour box or a low wall 1-3 cm away; sometimes a small shelf over it (closes +z).
  The face towards the edge stays free: other boxes keep 25 cm from the target.
- unreachable: a 2.4-3.0 m table; the target at least 1.15 m from every edge.
- cluttered: a larger table with 6-12 boxes, the target with 1-3 closed faces, and
  pillars on the floor that leave passages of 0.75-1.0 m for the base.
- place, rearrange, packing: see generate_rearrange.py (goals with `(On BOX REGION)`).
- sorting, clutter, distractors, nonmonotonic: the field's standard problem types, see
  generate_standard.py (each physics-checked with the robot's hand probe).
- occupied: the goal region holds another box, which must move out first (PDDLStream's 2-D
  `blocked` on the robot), see generate_occupied.py.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from treetamp.errors import InputError
from treetamp.world.checks import scene_problems
from treetamp.world.scenario import Box, Obstacle, Region, SceneSpec, Table, scene_to_yaml

FAMILIES = ("open", "blocked", "unreachable", "cluttered", "place", "rearrange", "packing", "kitchen",
            "sorting", "clutter", "distractors", "nonmonotonic", "occupied", "stacking")
REARRANGE_FAMILIES = ("place", "rearrange", "packing")
STANDARD_FAMILIES = ("sorting", "clutter", "distractors", "nonmonotonic")     # generate_standard.py
MAX_TRIES = 200


def rounded(v: float, nd: int = 3) -> float:
    v = round(float(v), nd)
    return 0.0 if v == 0 else v


class Builder:
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.tables: list[Table] = []
        self.obstacles: list[Obstacle] = []
        self.boxes: list[Box] = []
        self.regions: list[Region] = []
        self.goal: str | None = None          # None: (Holding target)

    def u(self, lo: float, hi: float, nd: int = 3) -> float:
        return rounded(self.rng.uniform(lo, hi), nd)

    def box_size(self, hmin: float = 0.08, hmax: float = 0.18) -> tuple[float, float, float]:
        return (self.u(0.04, 0.065), self.u(0.04, 0.065), self.u(hmin, hmax))

    def table(self, name: str, cx: float, cy: float, sx, sy, h) -> Table:
        t = Table(name, (rounded(cx), rounded(cy)), (rounded(sx), rounded(sy), rounded(h, 2)))
        self.tables.append(t)
        return t

    def edge_frame(self, t: Table, inset: float, along: float | None = None):
        """A point `inset` inside a random edge of t: (x, y, outward angle)."""
        side = int(self.rng.integers(4))
        hx, hy = t.size[0] / 2, t.size[1] / 2
        ang = (0.0, math.pi / 2, math.pi, -math.pi / 2)[side]
        half_along = (hy if side % 2 == 0 else hx) - 0.12
        a = self.u(-half_along, half_along) if along is None else along
        ux, uy = math.cos(ang), math.sin(ang)
        d = (hx if side % 2 == 0 else hy) - inset
        return t.center[0] + ux * d - uy * a, t.center[1] + uy * d + ux * a, ang

    def random_boxes(self, t: Table, n: int, start: int, keep_clear: tuple[float, float, float] | None):
        """n boxes anywhere on t, 2 cm apart, keeping `keep_clear` (x, y, radius) free."""
        placed = 0
        for _ in range(40 * n):
            if placed == n:
                break
            size = self.box_size()
            hx, hy = t.size[0] / 2 - 0.06, t.size[1] / 2 - 0.06
            x, y = self.u(t.center[0] - hx, t.center[0] + hx), self.u(t.center[1] - hy, t.center[1] + hy)
            if keep_clear and math.hypot(x - keep_clear[0], y - keep_clear[1]) < keep_clear[2]:
                continue
            b = Box(f"box{start + placed}", t.name, (x, y, self.u(-math.pi, math.pi)), size)
            if self.fits(b, 0.02):
                self.boxes.append(b)
                placed += 1

    def fits(self, item, gap: float) -> bool:
        from treetamp.world.checks import solids
        from treetamp.world.geometry import planar_penetration
        trial = self.spec("trial", "trial", (99.0, 99.0, 0.0), extra=item)
        sol = solids(trial)
        me = sol[item.name][1]
        for name, (_, s) in sol.items():
            if name == item.name or name == item.on or s.z1 <= me.z0 + 1e-6:
                continue
            if planar_penetration(me, s) > -gap:
                return False
        return not scene_problems(trial, {})

    def spec(self, name: str, family: str, base, target: str = "box0", extra=None,
             goal: str | None = None) -> SceneSpec:
        """The scene so far; the goal is `goal`, else self.goal, else (Holding target)."""
        boxes = list(self.boxes) + ([extra] if isinstance(extra, Box) else [])
        obstacles = list(self.obstacles) + ([extra] if isinstance(extra, Obstacle) else [])
        goal = goal or self.goal or f"(Holding {target})"
        return SceneSpec(name, family, tuple(rounded(v) for v in base), tuple(self.tables), tuple(obstacles),
                         tuple(boxes), goal, f"generated:{family}", tuple(self.regions))

    def robot_start(self, name: str, family: str, clearance=(0.5, 1.3)) -> SceneSpec | None:
        """Put the robot somewhere on the floor around the tables, not inside anything."""
        xs = [t.center[0] + s * t.size[0] / 2 for t in self.tables for s in (-1, 1)]
        ys = [t.center[1] + s * t.size[1] / 2 for t in self.tables for s in (-1, 1)]
        for _ in range(60):
            side = int(self.rng.integers(4))
            d = self.u(*clearance) + 0.25
            if side == 0:
                x, y = max(xs) + d, self.u(min(ys), max(ys))
            elif side == 1:
                x, y = min(xs) - d, self.u(min(ys), max(ys))
            elif side == 2:
                x, y = self.u(min(xs), max(xs)), max(ys) + d
            else:
                x, y = self.u(min(xs), max(xs)), min(ys) - d
            spec = self.spec(name, family, (x, y, self.u(-math.pi, math.pi)))
            if not scene_problems(spec, {}):
                return spec
        return None


def target_box(b: Builder, t: Table, inset: tuple[float, float]) -> tuple[Box, float, float, float]:
    x, y, ang = b.edge_frame(t, b.u(*inset))
    k = int(b.rng.integers(4))
    yaw = rounded(math.atan2(math.sin(ang + k * math.pi / 2), math.cos(ang + k * math.pi / 2)))
    size = b.box_size(0.1, 0.18)
    box = Box("box0", t.name, (rounded(x), rounded(y), yaw), size)
    b.boxes.append(box)
    return box, x, y, ang


def _blockers(b: Builder, t: Table, x: float, y: float, ang: float, size, sides: list[str]) -> None:
    """Close faces of the target (inward, left, right of the edge frame) with walls or boxes."""
    ux, uy = math.cos(ang), math.sin(ang)
    # The target's footprint radius along each frame axis (it is aligned with the frame).
    ext = max(size[0], size[1]) / 2
    for i, side in enumerate(sides):
        dirx, diry = {"in": (-ux, -uy), "left": (-uy, ux), "right": (uy, -ux)}[side]
        if side == "in":
            gap = b.u(0.012, 0.03)
        else:
            # Beyond the open fingers of a grasp from the edge (they reach 7 cm from the
            # axis), close enough that the 21 cm wide hand cannot come from this side.
            gap = rounded(max(0.012, 0.07 - ext) + b.u(0.01, 0.025))
        yaw = rounded(math.atan2(diry, dirx))
        if b.rng.uniform() < 0.5:
            thick, length, height = 0.02, b.u(0.15, 0.3), b.u(0.1, 0.25)
            if side != "in":
                length = rounded(min(length, 2 * ext))
        else:
            bs = b.box_size(size[2] * 0.8, 0.2)
            thick, length, height = bs
        d = ext + gap + thick / 2
        cx, cy = x + dirx * d, y + diry * d
        if side != "in":
            # Keep the blocker behind the target's outward face: the hand works there.
            back = length / 2 - ext + 0.005
            cx, cy = cx - ux * max(0.0, back), cy - uy * max(0.0, back)
        if thick == 0.02:
            item = Obstacle(f"wall{i}", t.name, (rounded(cx), rounded(cy), yaw), (thick, length, height))
        else:
            item = Box(f"box{len(b.boxes)}", t.name, (rounded(cx), rounded(cy), yaw), (thick, length, height))
        if b.fits(item, 0.0):
            (b.obstacles if isinstance(item, Obstacle) else b.boxes).append(item)


def _shelf(b: Builder, t: Table, x: float, y: float, ang: float, size) -> None:
    """A wall behind the target carrying a slab over it: closes +z."""
    ux, uy = math.cos(ang), math.sin(ang)
    ext = max(size[0], size[1]) / 2
    d = ext + 0.02 + 0.01
    post = Obstacle("shelf_post", t.name, (rounded(x - ux * d), rounded(y - uy * d), rounded(ang)),
                    (0.02, 0.2, rounded(size[2] + b.u(0.04, 0.07))))
    slab = Obstacle("shelf", "shelf_post", (post.pose[0], post.pose[1], rounded(ang)),
                    (rounded(2 * (d + ext + 0.03)), 0.2, 0.02))
    if b.fits(post, 0.0):
        b.obstacles.append(post)
        if b.fits(slab, 0.0):
            b.obstacles.append(slab)
        else:
            b.obstacles.pop()


def _one(family: str, name: str, rng: np.random.Generator) -> SceneSpec | None:
    if family == "stacking":
        from treetamp.world.generate_stacking import stacking_scene

        return stacking_scene(Builder(rng), name, 4)
    if family == "kitchen":
        from treetamp.world.generate_kitchen import kitchen_scene

        return kitchen_scene(Builder(rng), name, 2)
    if family in REARRANGE_FAMILIES:
        from treetamp.world.generate_rearrange import one_rearrange

        return one_rearrange(family, name, rng)
    if family in STANDARD_FAMILIES:
        from treetamp.world.generate_standard import one_standard

        return one_standard(family, name, rng)
    if family == "occupied":
        from treetamp.world.generate_occupied import one_occupied

        return one_occupied(name, rng)
    b = Builder(rng)
    if family == "unreachable":
        s = (b.u(2.4, 3.0, 2), b.u(2.4, 3.0, 2))
        t = b.table("table1", 0.0, 0.0, s[0], s[1], b.u(0.6, 0.9, 2))
        m = min(s) / 2 - 1.15
        b.boxes.append(Box("box0", "table1", (b.u(-m, m), b.u(-m, m), b.u(-math.pi, math.pi)), b.box_size()))
        b.random_boxes(t, int(rng.integers(2, 7)), 1, (b.boxes[0].pose[0], b.boxes[0].pose[1], 0.12))
        return b.robot_start(name, family)
    big = family == "cluttered"
    t = b.table("table1", 0.0, 0.0, b.u(1.2, 1.8, 2) if big else b.u(0.9, 1.6, 2),
                b.u(0.8, 1.2, 2) if big else b.u(0.6, 1.0, 2), b.u(0.6, 0.9, 2))
    target, x, y, ang = target_box(b, t, (0.08, 0.25) if family == "open" else (0.1, 0.2))
    if family == "blocked":
        sides = ["in", "left", "right"]
        rng.shuffle(sides)
        n = int(rng.integers(2, 4))
        _blockers(b, t, x, y, ang, target.size, sides[:n])
        if "in" not in sides[:n] and rng.uniform() < 0.5:
            _shelf(b, t, x, y, ang, target.size)
    elif family == "cluttered":
        sides = ["in", "left", "right"]
        rng.shuffle(sides)
        _blockers(b, t, x, y, ang, target.size, sides[:int(rng.integers(1, 4))])
    n_other = int(rng.integers(6, 13)) if big else int(rng.integers(1, 5))
    # Only the placed blockers may close the target's sides: a random box within reach of the
    # 21 cm hand could close the one free face too (blocked-0-032 once had no graspable side).
    b.random_boxes(t, n_other, len(b.boxes), (x, y, 0.12 if family == "open" else 0.25))
    if big:
        _pillars(b, t, x, y, ang)
    return b.robot_start(name, family, (1.2, 1.8) if big else (0.5, 1.3))


def _pillars(b: Builder, t: Table, x: float, y: float, ang: float) -> None:
    """Floor pillars around the table leaving base-sized passages, never in front of the target."""
    ux, uy = math.cos(ang), math.sin(ang)
    hx, hy = t.size[0] / 2, t.size[1] / 2
    for i in range(int(b.rng.integers(2, 5))):
        for _ in range(30):
            side = int(b.rng.integers(4))
            d = b.u(0.75, 1.0)                 # passage between table and pillar
            w = b.u(0.2, 0.5)
            if side < 2:
                px = t.center[0] + (1 if side == 0 else -1) * (hx + d + 0.15)
                py = b.u(t.center[1] - hy - 1.0, t.center[1] + hy + 1.0)
            else:
                py = t.center[1] + (1 if side == 2 else -1) * (hy + d + 0.15)
                px = b.u(t.center[0] - hx - 1.0, t.center[0] + hx + 1.0)
            # keep the area in front of the target free for the base
            rx, ry = px - x, py - y
            if rx * ux + ry * uy > -0.2 and abs(-rx * uy + ry * ux) < 1.2:
                continue
            o = Obstacle(f"pillar{i}", "floor", (rounded(px), rounded(py), 0.0), (0.3, w, b.u(0.8, 1.5)))
            if b.fits(o, 0.7):
                b.obstacles.append(o)
                break


def generate_scenes(family: str, count: int, seed: int) -> list[SceneSpec]:
    """`count` valid scenes of a family; the same (family, count, seed) gives the same scenes."""
    if family not in FAMILIES:
        raise InputError(f"unknown family {family!r} (one of {', '.join(FAMILIES)})", "<generate>")
    if count < 0:
        raise InputError("count must be >= 0", "<generate>")
    rng = np.random.default_rng(seed)
    return [first_valid(lambda name: _one(family, name, rng), f"{family}-{seed}-{i:03d}", family)
            for i in range(count)]


def first_valid(draw, name: str, family: str) -> SceneSpec:
    """The first of up to MAX_TRIES scenes `draw(name)` makes that passes a file's checks."""
    for _ in range(MAX_TRIES):
        spec = draw(name)
        if spec is not None and not scene_problems(spec, {}):
            return spec
    raise RuntimeError(f"could not generate a valid {family} scene ({name})")


def write_scenes(specs, out_dir) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in specs:
        path = out / f"{s.name}.yaml"
        path.write_text(scene_to_yaml(s), encoding="utf-8")
        paths.append(path)
    return paths
