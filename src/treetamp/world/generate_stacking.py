"""The stacking family (Lagriffoul et al.'s stacking problem on the mobile robot): build a tower.

n boxes of 5 cm (footprint 4.6-5 cm, 5 cm high; each fits on any other) stand on table1,
each within 0.22 m of an edge and 12 cm from every other, so each has free sides and a free
top. Goal: box0 on box1, box1 on box2, ..., a tower of n on box{n-1} where it stands. A tower of
7 reaches 0.35 m above the table top (0.6-0.75 m high): within the arm's reach from the
floor. Solvable by construction (every box free, the tower's top free for the next one);
infeasible without the stacking moves (the goal is On facts between boxes that stand apart).
"""
from __future__ import annotations

import math

import numpy as np

from treetamp.world.generate import Builder, first_valid, rounded
from treetamp.world.generate_rearrange import wrap_yaw
from treetamp.world.scenario import Box, SceneSpec

MAX_BOXES = 7


def stacking_scene(b: Builder, name: str, n: int) -> SceneSpec | None:
    t1 = b.table("table1", 0.0, 0.0, b.u(1.0, 1.6, 2), b.u(0.7, 1.0, 2), b.u(0.6, 0.75, 2))
    side = b.u(0.046, 0.05)
    for i in range(n):
        for _ in range(60):
            x, y, ang = b.edge_frame(t1, b.u(0.08, 0.22))
            yaw = wrap_yaw(ang + int(b.rng.integers(4)) * math.pi / 2)
            box = Box(f"box{i}", t1.name, (rounded(x), rounded(y), yaw), (side, side, 0.05))
            if b.fits(box, 0.12):
                b.boxes.append(box)
                break
        else:
            return None
    # box0 ends on top (the target, as in every family): box0 on box1, ..., on box{n-1}.
    b.goal = "(and " + " ".join(f"(On box{i} box{i + 1})" for i in range(n - 1)) + ")"
    return b.robot_start(name, "stacking")


def stacking_scenes(count: int, seed: int, n_boxes: int = 4) -> list[SceneSpec]:
    """Towers of n_boxes (2..7): `stacking-{seed}-{i:03d}` (stacking{n}-... when n != 4)."""
    if not 2 <= n_boxes <= MAX_BOXES:
        raise ValueError(f"n_boxes must be 2..{MAX_BOXES}")
    rng = np.random.default_rng(seed)
    prefix = "stacking" if n_boxes == 4 else f"stacking{n_boxes}"
    return [first_valid(lambda nm: stacking_scene(Builder(rng), nm, n_boxes), f"{prefix}-{seed}-{i:03d}",
                        "stacking") for i in range(count)]
