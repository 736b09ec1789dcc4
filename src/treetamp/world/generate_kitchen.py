"""The kitchen family (task `kitchen`): boxes to clean in a sink, cook on a stove, serve.

Drawn like the other families (one default_rng, every value rounded, rejection-sampled
until the file checks pass). table1 holds the n boxes (2 by default, up to 4), each
within 0.25 m of an edge and 12 cm from every other, so every box has free faces, plus
the empty plate region `plate1`. table2, 1.0-2.0 m of floor away beside table1, holds
`sink1` (kind sink) and `stove1` (kind stove), each square, big enough for every box at
once (the packing witness of generate_rearrange), centred 0.12-0.25 m from an edge and
not overlapping. Goal: every box Cleaned and Cooked, box0 On plate1.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from treetamp.world.generate import Builder, first_valid, rounded
from treetamp.world.generate_rearrange import edge_tray, second_table, wrap_yaw
from treetamp.world.scenario import Box, SceneSpec

MAX_BOXES = 4


def _overlap(a, b, gap: float = 0.03) -> bool:
    """Whether two axis-aligned regions come closer than `gap` (exactly `gap` apart is clear).
    This arithmetic decides which scenes are drawn, and on the millimetre grid distances tie:
    in bounds form (or geometry.rects_overlap) 359 of 1.4 M grid cases would decide otherwise."""
    return (abs(a.center[0] - b.center[0]) < (a.size[0] + b.size[0]) / 2 + gap
            and abs(a.center[1] - b.center[1]) < (a.size[1] + b.size[1]) / 2 + gap)


def kitchen_scene(b: Builder, name: str, n: int) -> SceneSpec | None:
    t1 = b.table("table1", 0.0, 0.0, b.u(1.0, 1.6, 2), b.u(0.7, 1.0, 2), b.u(0.6, 0.9, 2))
    for i in range(n):
        for _ in range(60):
            x, y, ang = b.edge_frame(t1, b.u(0.08, 0.22))
            yaw = wrap_yaw(ang + int(b.rng.integers(4)) * math.pi / 2)
            box = Box(f"box{i}", t1.name, (rounded(x), rounded(y), yaw), b.box_size(0.08, 0.14))
            if b.fits(box, 0.12):
                b.boxes.append(box)
                break
        else:
            return None
    plate = edge_tray(b, t1, 0.2, 0.2, "plate1")
    if plate is None or any(math.hypot(bx.pose[0] - plate.center[0], bx.pose[1] - plate.center[1]) < 0.25
                            for bx in b.boxes):
        return None
    t2 = second_table(b, t1)
    cell = max(math.hypot(bx.size[0], bx.size[1]) for bx in b.boxes) + 0.03
    side = rounded(min(0.32, math.sqrt(n) * cell * b.u(1.0, 1.06)))
    sink = edge_tray(b, t2, side, side, "sink1")
    stove = edge_tray(b, t2, side, side, "stove1")
    if sink is None or stove is None or _overlap(sink, stove):
        return None
    b.regions += [plate, replace(sink, kind="sink"), replace(stove, kind="stove")]
    facts = [f"(Cleaned box{i}) (Cooked box{i})" for i in range(n)]
    b.goal = "(and " + " ".join(facts) + " (On box0 plate1))"
    spec = b.robot_start(name, "kitchen")
    return replace(spec, task="kitchen") if spec is not None else None


def kitchen_scenes(count: int, seed: int, n_boxes: int = 2) -> list[SceneSpec]:
    """Kitchen scenes with n_boxes boxes, `kitchen-{seed}-{i:03d}` (kitchen{n}-... when n != 2)."""
    if not 1 <= n_boxes <= MAX_BOXES:
        raise ValueError(f"n_boxes must be 1..{MAX_BOXES}")
    rng = np.random.default_rng(seed)
    prefix = "kitchen" if n_boxes == 2 else f"kitchen{n_boxes}"
    return [first_valid(lambda nm: kitchen_scene(Builder(rng), nm, n_boxes), f"{prefix}-{seed}-{i:03d}", "kitchen")
            for i in range(count)]
