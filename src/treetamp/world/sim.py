"""The simulated world of one scene: loaded once, then moved by pose resets.

Every World owns its own pybullet DIRECT client, so several may coexist in a process
(every call passes physicsClientId). Nothing is ever simulated dynamically: all bodies
are static (mass 0) and the robot is loaded with useFixedBase; the state is set with
resetBasePositionAndOrientation / resetJointState.

save()/restore(): the whole mutable state is tiny (base pose, 9 joints, box poses, the
held object), so a snapshot is kept in Python and restored by pose resets. This costs
microseconds, while pybullet.saveState costs ~7 ms with the Panda loaded and keeps every
state in memory until removeState; the search saves a state at every node.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np
import pybullet as p

from treetamp.world import robot as R
from treetamp.world.client import BulletClient, yaw_quat
from treetamp.world.collision import PROBE_PARK, CollisionChecker
from treetamp.world.ik import ArmIK
from treetamp.world.kinematics import ArmChain, matrix_quat, quat_matrix
from treetamp.world.scenario import SceneSpec
from treetamp.world.types import ArmConf, BaseConf, Grasp

FLOOR_THICKNESS = 0.05
RELEASE_GAP = 0.008     # m per finger beyond the box when the hand lets go
COLOURS = {"table": (0.6, 0.45, 0.3, 1), "obstacle": (0.45, 0.45, 0.5, 1),
           "box": (0.2, 0.5, 0.85, 1), "target": (0.9, 0.3, 0.2, 1), "floor": (0.85, 0.85, 0.85, 1)}


@dataclass
class Counters:
    collision_checks: int = 0
    ik_calls: int = 0
    ik_solves: int = 0                  # single descents inside IK calls (restarts)
    streams: dict[str, int] = field(default_factory=dict)

    def count(self, stream: str) -> None:
        self.streams[stream] = self.streams.get(stream, 0) + 1

    def as_dict(self) -> dict:
        return {"collision_checks": self.collision_checks, "ik_calls": self.ik_calls,
                "ik_solves": self.ik_solves, **{f"calls.{k}": v for k, v in self.streams.items()}}


@dataclass(frozen=True)
class _Snapshot:
    base: tuple[float, float, float]
    arm: tuple[float, ...]
    fingers: float
    held: tuple[str, Grasp] | None
    boxes: tuple[tuple[str, tuple[float, float, float, float]], ...]
    released: str | None = None


def release_opening(grasp: Grasp) -> float:
    """Per-finger opening with which the hand lets a box go."""
    return min(R.FINGER_OPEN, grasp.width / 2 + RELEASE_GAP)


def pose_matrix(pos, quat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_matrix(quat)
    t[:3, 3] = pos
    return t


def base_matrix(base) -> np.ndarray:
    x, y, yaw = base
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


@functools.lru_cache(maxsize=4)
def _chain(urdf: str) -> tuple[str, ArmChain]:
    """URDF text and arm chain, parsed once per process (ArmChain is immutable)."""
    with open(urdf) as fh:
        text = fh.read()
    return text, ArmChain(text, R.TCP_LINK)


class World(BulletClient):
    def __init__(self, spec: SceneSpec, visual_robot: bool = False) -> None:
        self.connect()
        urdf = R.robot_urdf_path(visual_robot)
        self.robot = p.loadURDF(urdf, useFixedBase=True, physicsClientId=self.cid)
        self.model = R.robot_model(p, self.robot, urdf, self.cid)
        self._sim_robot = None          # what set_robot last put in the simulator
        self.urdf_text, self.chain = _chain(urdf)
        self.ik = ArmIK(self.chain, self.model.lower, self.model.upper)
        # A free-floating hand for cheap grasp checks, parked far below the floor.
        self.probe = p.loadURDF(R.gripper_urdf_path(), basePosition=PROBE_PARK, useFixedBase=True,
                                physicsClientId=self.cid)
        for j in range(p.getNumJoints(self.probe, physicsClientId=self.cid)):
            if p.getJointInfo(self.probe, j, physicsClientId=self.cid)[2] == p.JOINT_PRISMATIC:
                p.resetJointState(self.probe, j, R.FINGER_OPEN, physicsClientId=self.cid)
        self.bodies: dict[str, int] = {}
        self._load(spec)

    def reload(self, spec: SceneSpec) -> None:
        """Switch to another scene in the same client: the robot and the probe stay loaded
        (loading them is most of a fresh World's ~25 ms), the scene's bodies are rebuilt and
        every piece of state starts afresh, as in a new World."""
        # Collision shapes stay: PyBullet refuses to free a shape a removed body used
        # (a few hundred bytes a box, measured harmless over thousands of reloads).
        for body in self.bodies.values():
            p.removeBody(body, physicsClientId=self.cid)
        self._load(spec)

    def _load(self, spec: SceneSpec) -> None:
        self.spec = spec
        self.counters = Counters()
        self.bodies = {}
        self.kinds: dict[str, str] = {}
        self.names: dict[int, str] = {}
        self.sizes: dict[str, tuple[float, float, float]] = {}
        self._snapshots: dict[int, _Snapshot] = {}
        self._next_token = 0
        # Box poses as sync last put them in the simulator; a box moved any other way (the
        # held one, a placement probe) is dropped from it by move_body, so sync resets it.
        self._sim_boxes: dict[str, tuple[float, float, float, float]] = {}
        # Forgotten too: a stream interrupted at its solve's time limit (engine/budget.py) may
        # have stopped between a PyBullet reset and set_robot's note of it.
        self._sim_robot = None
        self._build_scene()
        self.base: tuple[float, float, float] = tuple(spec.robot_base)
        self.arm: tuple[float, ...] = R.TUCKED
        self.fingers = R.FINGER_OPEN
        self.held: tuple[str, Grasp] | None = None
        # The box just set down, still between the open fingers until the arm leaves it.
        self.released: str | None = None
        self.box_poses: dict[str, tuple[float, float, float, float]] = {
            b.name: (b.pose[0], b.pose[1], spec.bottom(b) + b.size[2] / 2, b.pose[2]) for b in spec.boxes}
        self.sync()
        self.collision = CollisionChecker(self)

    # ------------------------------------------------------------ building
    def _add_box(self, name: str, kind: str, size, center, yaw: float) -> int:
        half = [s / 2 for s in size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        colour = COLOURS["target" if name == self.spec.target else kind]
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour, physicsClientId=self.cid)
        body = p.createMultiBody(0, col, vis, basePosition=center, baseOrientation=yaw_quat(yaw),
                                 physicsClientId=self.cid)
        self.bodies[name], self.kinds[name], self.names[body] = body, kind, name
        self.sizes[name] = tuple(size)
        return body

    def _build_scene(self) -> None:
        s = self.spec
        self._add_box("floor", "floor", (40.0, 40.0, FLOOR_THICKNESS), (0, 0, -FLOOR_THICKNESS / 2), 0.0)
        for t in s.tables:
            self._add_box(t.name, "table", t.size, (t.center[0], t.center[1], t.size[2] / 2), 0.0)
        for o in s.obstacles:
            z = s.bottom(o) + o.size[2] / 2
            self._add_box(o.name, "obstacle", o.size, (o.pose[0], o.pose[1], z), o.pose[2])
        for b in s.boxes:
            z = s.bottom(b) + b.size[2] / 2
            self._add_box(b.name, "box", b.size, (b.pose[0], b.pose[1], z), b.pose[2])

    # ------------------------------------------------------------ low-level setting
    def set_robot(self, base, arm, fingers: float | None = None) -> None:
        """Put the simulated robot at a configuration (scratch: the logical state is unchanged).

        This is the only writer of the robot's pose and joints (nothing steps the physics),
        so it remembers what it set and skips a reset that would change nothing: a base
        planner moves only the base, an arm planner only the arm, and each reset that moves
        the robot costs ~5 us (forward kinematics and broad-phase boxes of every link)."""
        last = self._sim_robot              # (base, arm, fingers) last set, None at first
        base = (float(base[0]), float(base[1]), float(base[2]))
        arm = tuple(map(float, arm))
        if fingers is not None:
            fingers = float(fingers)
        elif last is not None:
            fingers = last[2]               # unchanged (None: as loaded, never set)
        if last is None or last[0] != base:
            x, y, yaw = base
            p.resetBasePositionAndOrientation(self.robot, (x, y, 0.0), yaw_quat(yaw), physicsClientId=self.cid)
        if last is None or last[1] != arm or last[2] != fingers:
            # All joints in one call: nine resetJointState calls cost ~45 us.
            joints, values = self.model.arm_joints, [[v] for v in arm]
            if fingers is not None:
                joints = joints + self.model.finger_joints
                values += [[fingers], [fingers]]
            p.resetJointStatesMultiDof(self.robot, joints, values, physicsClientId=self.cid)
        self._sim_robot = (base, arm, fingers)

    def tcp_matrix(self, base, arm) -> np.ndarray:
        """World pose of the tool point, from the numpy chain (no simulator call)."""
        tip, _, _ = self.chain.fk(arm)
        return base_matrix(base) @ tip

    def tcp_pose_sim(self) -> np.ndarray:
        """World pose of the tool point as pybullet computes it for the current joints."""
        st = p.getLinkState(self.robot, self.model.tcp_link, computeForwardKinematics=True,
                            physicsClientId=self.cid)
        return pose_matrix(st[4], st[5])

    def object_matrix(self, name: str) -> np.ndarray:
        x, y, z, yaw = self.box_poses[name]
        m = base_matrix((x, y, yaw))
        m[2, 3] = z
        return m

    def set_body_matrix(self, name: str, m: np.ndarray) -> None:
        self.move_body(name, tuple(m[:3, 3]), matrix_quat(m[:3, :3]))

    def move_body(self, name: str, pos, quat) -> None:
        """Move a body for scratch (the logical state is unchanged); sync puts it back. The one
        way code outside sync may move a box: sync then knows to reset it."""
        self._sim_boxes.pop(name, None)
        p.resetBasePositionAndOrientation(self.bodies[name], pos, quat, physicsClientId=self.cid)

    def place_held(self, base, arm) -> None:
        """Move the held object (if any) with the hand of a scratch configuration.

        The callers set the robot there first (set_robot), so the tool frame is read from
        the simulator's link state (~6 us) instead of the Python chain (~30 us): it is every
        collision check of a held box. Another configuration falls back to the chain."""
        if self.held is not None:
            obj, grasp = self.held
            last = self._sim_robot
            if (last is not None and last[0] == tuple(map(float, base))
                    and last[1] == tuple(map(float, arm))):
                st = p.getLinkState(self.robot, self.model.tcp_link, physicsClientId=self.cid)
                tcp = pose_matrix(st[4], st[5])
            else:
                tcp = self.tcp_matrix(base, arm)
            self.set_body_matrix(obj, tcp @ _hand_to_object(grasp.pose))

    def sync(self) -> None:
        """Put the simulator back at the logical state."""
        self.set_robot(self.base, self.arm, self.fingers)
        # Only the boxes not already where sync last put them: a reset costs ~3-5 us, and
        # a search syncs after every stream call and before every step.
        last = self._sim_boxes
        for name, pose in self.box_poses.items():
            if last.get(name) != pose:
                x, y, z, yaw = pose
                p.resetBasePositionAndOrientation(self.bodies[name], (x, y, z), yaw_quat(yaw),
                                                  physicsClientId=self.cid)
                last[name] = pose
        self.place_held(self.base, self.arm)

    # ------------------------------------------------------------ actions on the logical state
    def apply_base(self, q) -> None:
        self.base = tuple(q.as_tuple()) if isinstance(q, BaseConf) else tuple(float(v) for v in q)
        self.sync()

    def apply_arm(self, conf) -> None:
        joints = conf.joints if isinstance(conf, ArmConf) else conf
        self.arm = tuple(float(v) for v in joints)
        if self.held is None and self.released is not None and self.arm == R.TUCKED:
            # Back at the tucked posture after letting a box go: the hand opens wide again
            # (the planner and the validator both step through here).
            self.fingers, self.released = R.FINGER_OPEN, None
        self.sync()

    def attach(self, obj: str, grasp: Grasp) -> None:
        if self.kinds.get(obj) != "box":
            raise ValueError(f"cannot attach {obj!r}: not a movable box")
        self.held = (obj, grasp)
        self.released = None
        self.fingers = max(0.0, min(R.FINGER_OPEN, grasp.width / 2))
        self.sync()

    def detach(self, obj: str) -> None:
        if self.held is None or self.held[0] != obj:
            raise ValueError(f"{obj!r} is not held")
        m = self.tcp_matrix(self.base, self.arm) @ _hand_to_object(self.held[1].pose)
        yaw = math.atan2(m[1, 0], m[0, 0])
        self.box_poses[obj] = (float(m[0, 3]), float(m[1, 3]), float(m[2, 3]), yaw)
        # The fingers open just enough to let go: wide open they could touch a neighbour
        # in a tightly packed region.
        self.fingers = release_opening(self.held[1])
        self.held = None
        self.released = obj
        self.sync()

    # ------------------------------------------------------------ state tokens
    def save(self) -> int:
        token = self._next_token
        self._next_token += 1
        self._snapshots[token] = _Snapshot(self.base, self.arm, self.fingers, self.held,
                                           tuple(self.box_poses.items()), self.released)
        return token

    def restore(self, token: int) -> None:
        s = self._snapshots[token]
        self.base, self.arm, self.fingers, self.held = s.base, s.arm, s.fingers, s.held
        self.released = s.released
        self.box_poses = dict(s.boxes)
        self.sync()

    def forget(self, token: int) -> None:
        self._snapshots.pop(token, None)


    # ------------------------------------------------------------ queries
    def movable(self) -> Iterable[str]:
        return (n for n, k in self.kinds.items() if k == "box")

    def support_of(self, obj: str) -> str:
        return self.spec.box(obj).on


@functools.lru_cache(maxsize=256)
def _hand_to_object(grasp_pose) -> np.ndarray:
    """The object in the tool frame of a grasp: every collision check of a held box moves it
    by this, and inverting it each time was ~8 % of a sorting solve's profile. Read-only."""
    m = np.linalg.inv(pose_matrix(*grasp_pose))
    m.flags.writeable = False
    return m
