"""Grasp geometry for boxes and the Panda's parallel gripper.

Tool frame (panda_grasptarget, between the fingertips): z is the approach direction
(from the hand into the object), y the axis the fingers close along. For direction d
with face normal n (object frame) the tool z is -n; the fingers close across a
horizontal extent of the box, so the thin side of the hand (x) is vertical for side
grasps and the hand can work close to the table top.
"""
from __future__ import annotations

import numpy as np

from treetamp.world import robot as R
from treetamp.world.kinematics import matrix_quat
from treetamp.world.types import Direction, Grasp

APPROACH = 0.10          # m the pre-grasp backs off along the tool's -z
DEPTH = 0.02             # m the tool point goes past the face: keeps the 21 cm wide hand
                         # 8 mm clear of neighbours flush with that face
WIDTH_CLEARANCE = 0.008  # m the open fingers keep from the box on both sides together
SIDE_CLEARANCE = 0.045   # m from the support top to the tool point in a side grasp
MIN_HOLD = 0.01          # m of box the fingers must cover below the top in a side grasp


def max_width() -> float:
    return R.MAX_OPENING - WIDTH_CLEARANCE


def finger_axes(direction: Direction, size) -> list[tuple[int, float]]:
    """Box axes (0 = x, 1 = y) the fingers may close across, with their extents, best first.

    From the top both horizontal axes work (the narrower first); from a side, the
    horizontal axis across the face."""
    if direction is Direction.PZ:
        options = [(0, size[0]), (1, size[1])]
        options.sort(key=lambda o: o[1])
    elif direction in (Direction.PX, Direction.NX):
        options = [(1, size[1])]
    else:
        options = [(0, size[0])]
    return [o for o in options if o[1] <= max_width()]


def finger_axis(direction: Direction, size) -> tuple[int, float] | None:
    axes = finger_axes(direction, size)
    return axes[0] if axes else None


def side_height(size) -> float | None:
    """Tool height in the object frame for a side grasp, or None if the box is too short."""
    z = max(0.0, -size[2] / 2 + SIDE_CLEARANCE)
    return z if z <= size[2] / 2 - MIN_HOLD else None


def infeasible_reason(direction: Direction, size) -> str | None:
    """Cheap geometric reasons why a direction can never work on this box."""
    if finger_axis(direction, size) is None:
        ext = size[0] if direction in (Direction.PY, Direction.NY) else size[1]
        if direction is Direction.PZ:
            ext = min(size[0], size[1])
        return f"box is {ext:.3f} m wide, the gripper opens {max_width():.3f} m"
    if direction is not Direction.PZ and side_height(size) is None:
        return f"box is {size[2]:.3f} m tall, too short for a side grasp above its support"
    return None


def make_grasp(obj: str, direction: Direction, size, choice: int = 0) -> Grasp | None:
    """The grasp for a direction; `choice` indexes finger_axes (the alternatives)."""
    axes = finger_axes(direction, size)
    if choice >= len(axes):
        return None
    axis, extent = axes[choice]
    n = np.array(direction.normal)
    z = -n
    y = np.zeros(3)
    y[axis] = 1.0
    x = np.cross(y, z)
    rot = np.column_stack([x, y, z])
    half = np.array(size) / 2
    k = int(np.argmax(np.abs(n)))
    depth = min(DEPTH, half[k])
    pos = n * (half[k] - depth)
    if direction is not Direction.PZ:
        h = side_height(size)
        if h is None:
            return None
        pos[2] = h
    return Grasp(obj, direction, (tuple(float(v) for v in pos), matrix_quat(rot)), APPROACH, float(extent))
