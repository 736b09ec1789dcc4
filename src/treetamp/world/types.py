"""Values that streams produce and the world consumes (re-exported by treetamp.streams.pick).

They live in world/ so that plan validation (world/validate.py) can replay them without
importing the streams layer: dependencies point downwards only (DESIGN §2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum


class Direction(str, Enum):
    """Side of the object the gripper comes from, in the OBJECT frame (never the bottom)."""

    PZ = "+z"
    PX = "+x"
    NX = "-x"
    PY = "+y"
    NY = "-y"

    def __str__(self) -> str:
        return self.value

    @property
    def normal(self) -> tuple[float, float, float]:
        return {"+z": (0.0, 0.0, 1.0), "+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0),
                "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0)}[self.value]


DIRECTIONS: tuple[Direction, ...] = (Direction.PZ, Direction.PX, Direction.NX, Direction.PY, Direction.NY)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Joints = tuple[float, ...]


@dataclass(frozen=True)
class Grasp:
    """Pose of the gripper's tool point (panda_grasptarget) in the object frame.

    `approach` is how far the pre-grasp backs off along the tool's own -z axis."""

    obj: str
    direction: Direction
    pose: tuple[Vec3, Quat]
    approach: float
    width: float = 0.0            # box extent between the fingers

    def __str__(self) -> str:
        return f"grasp({self.obj},{self.direction})"


@dataclass(frozen=True)
class BaseConf:
    x: float
    y: float
    yaw: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)

    def __str__(self) -> str:
        return f"base({self.x:.3f},{self.y:.3f},{self.yaw:.3f})"


@dataclass(frozen=True)
class ArmConf:
    """Arm joints at the grasp and at the pre-grasp (7 each)."""

    joints: Joints
    pregrasp: Joints


@dataclass(frozen=True)
class Placement:
    """A box's resting pose on a surface (a table or a region): centre (x, y, z), yaw."""

    obj: str
    surface: str
    x: float
    y: float
    z: float
    yaw: float

    def __str__(self) -> str:
        return f"place({self.obj},{self.surface},{self.x:.3f},{self.y:.3f})"


@dataclass(frozen=True)
class BaseTraj:
    """A base path; `stow` is the arm motion made first, at the start base, to take the arm
    (and the box it holds) from a grasp or a placement to a posture to drive with."""

    waypoints: tuple[BaseConf, ...]
    length: float
    stow: "ArmTraj | None" = None


@dataclass(frozen=True)
class ArmTraj:
    """Joint-space path; path[0] is the start conf, path[-1] the grasp conf."""

    path: tuple[Joints, ...]
    length: float


def angle_diff(a: float, b: float) -> float:
    """a - b wrapped to (-pi, pi]."""
    d = (a - b + math.pi) % (2 * math.pi) - math.pi
    return d if d != -math.pi else math.pi


BASE_ROT_WEIGHT = 0.25   # m per rad of base turn in path lengths (footprint half-diagonal ~0.35)


def base_distance(a: BaseConf, b: BaseConf) -> float:
    return math.hypot(a.x - b.x, a.y - b.y) + BASE_ROT_WEIGHT * abs(angle_diff(a.yaw, b.yaw))


def joint_distance(a: Joints, b: Joints) -> float:
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))
