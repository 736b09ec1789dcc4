"""Streams with a box in the hand (DESIGN §11): placements, and taking the arm out of a grasp.

PlaceStreams extends the pick streams; everything they compute sees the world as it is at
the node (boxes moved earlier on the branch included) and checks the held box with the arm.

- `placement(o, s, seed)`: a seed in [0,1]^3 -> a stable pose of o on surface s (a table
  top or a region): (x, y) inside s with the whole footprint, a yaw, the bottom on the
  table. It must keep PLACE_GAP from every body but that table, where the boxes stand now.
- A placement reuses the pick chain: base ring, IK and arm motion take the Placement as
  the box's pose (PickStreams.object_matrix), and the pre-pose is LIFT above it.
- Stowing: a pick leaves the arm at the grasp, a place at the placement. Before the base
  drives or the arm goes for another grasp, the arm leaves: holding a box, lift it LIFT
  straight up (else slide it back along the approach), then to a carry posture (the box
  over the base, checked against the robot); after a place, back the hand out along its
  approach (else up), then to the tucked posture; in both cases the hand is pulled in and
  up in a straight line before the joint-space move. plan-free-motion returns that motion
  as BaseTraj.stow; plan-arm-motion as its prefix.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as p

from treetamp.streams.grasps import APPROACH
from treetamp.engine.kinds import Failed
from treetamp.streams.pick import LIFT, PickStreams, stream_method
from treetamp.world import robot as R
from treetamp.world.collision import PROBE_PARK
from treetamp.world.goals import initial_pose_name, surface_rect
from treetamp.world.placing import placement_from_seed
from treetamp.world.sim import base_matrix
from treetamp.world.motion import ARM_RES, edge_free, plain_diff, rrt_connect, shortcut, via_path
from treetamp.world.types import ArmConf, ArmTraj, BaseConf, BaseTraj, Placement, joint_distance

PLACE_GAP = 0.01          # m a box set down in a region keeps from every other body
PULL, RAISE = 0.15, 0.10  # m: after a lift or a back-out, the hand comes in and up so much
STACK_GAP = 0.005         # m a box set on a stack keeps from every body but the one below
STACK_SLACK = 0.003       # m a stacked footprint may stick out of the top below (rounding)
ASIDE_GAP = 0.05          # m on a table top: room for the hand beside it, now and later
# Postures to drive with a box in the hand, tried in order: the hand raised over the base
# so that the box hangs above every table (its bottom at 0.85-0.9 m) within 0.13-0.16 m of
# the base's centre. Chosen from 840 postures on a grid (joints 1, 2, 4, 6) as those that
# held all six grasps of a 6.5 x 6.5 x 18 cm box free of the robot and of a 0.6-0.9 m table
# with a 30 cm wall, 0.33-0.40 m in front of the base, with the least reach; arm pointing
# forward first (the nearest to a grasp), then folded back.
CARRY = (
    (0.0, -1.5, 0.0, -1.9, 0.0, 0.8, 0.785),
    (0.0, -1.2, 0.0, -1.9, 0.0, 0.4, 0.785),
    (2.9, -0.6, 0.0, -1.9, 0.0, 0.4, 0.785),
    (2.9, -0.3, 0.0, -1.9, 0.0, 0.4, 0.785),
    (2.9, -0.6, 0.0, -2.2, 0.0, 0.8, 0.785),
)
STOWED = frozenset((R.TUCKED,) + CARRY)


class PlaceStreams(PickStreams):
    # ------------------------------------------------------------ sample-place-pose
    @stream_method("sample-place-pose")
    def placement(self, obj: str, surface: str, seed) -> Placement | Failed:
        w = self.world
        self._obj_size(obj)
        try:
            table = surface_rect(w.spec, surface)[0]
            got = placement_from_seed(w.spec, obj, surface, seed)
        except KeyError:
            return Failed("unknown-surface", f"no table or region {surface!r}")
        if got is None:
            return Failed("no-room", f"{obj} is wider than {surface} at this yaw")
        x, y, z, yaw = got
        pose = Placement(obj, surface, x, y, z, yaw)
        gap = ASIDE_GAP if surface == table else PLACE_GAP
        hit = self._placement_hit(obj, pose, table, gap)
        if hit:
            # A box in the way is named (with its initial pose's object): the engine blames
            # it only if it still stands there and most placements fail on it (search/blame.py).
            named = (hit, initial_pose_name(hit)) if w.kinds.get(hit) == "box" else ()
            return Failed("occupied", f"{obj} on {surface} at ({x:.3f}, {y:.3f}) "
                          f"comes within {gap * 100:.0f} cm of {hit}", culprits=named)
        return pose

    # ------------------------------------------------------------ sample-stack-pose
    @stream_method("sample-stack-pose")
    def stack_placement(self, obj: str, below: str, seed) -> Placement | Failed:
        """`obj` centred on the top face of box `below` where it stands now, turned by a
        quarter turn the seed picks; refused when its footprint would stick out of the top
        (a box only goes onto one at least as wide) or it comes within 5 mm of another body."""
        w = self.world
        sx, sy, sz = self._obj_size(obj)
        try:
            bx, by, bz = self._obj_size(below)
        except KeyError:
            return Failed("unknown-surface", f"{below!r} is not a box")
        if w.held is not None and w.held[0] == below:
            return Failed("in-hand", f"{below} is in the hand")
        m = w.object_matrix(below)
        yaw_below = math.atan2(m[1, 0], m[0, 0])
        turn = int(np.clip(np.asarray(seed, dtype=float).reshape(-1)[0], 0.0, 0.999) * 4)
        wide, deep = (sx, sy) if turn % 2 == 0 else (sy, sx)
        if wide > bx + 2 * STACK_SLACK or deep > by + 2 * STACK_SLACK:
            return Failed("no-room", f"{obj} ({sx * 100:.1f} x {sy * 100:.1f} cm) does not fit on "
                          f"{below}'s top ({bx * 100:.1f} x {by * 100:.1f} cm) at this turn")
        yaw = math.remainder(yaw_below + turn * math.pi / 2, 2 * math.pi)
        pose = Placement(obj, below, round(float(m[0, 3]), 5), round(float(m[1, 3]), 5),
                         round(float(m[2, 3] + bz / 2 + sz / 2), 5), round(yaw, 5))
        hit = self._placement_hit(obj, pose, below, STACK_GAP)
        if hit:
            return Failed("occupied", f"{obj} on {below} comes within {STACK_GAP * 1000:.0f} mm of {hit}")
        return pose

    def _placement_hit(self, obj: str, pose: Placement, table: str, gap: float) -> str | None:
        """The first body within `gap` of the box at `pose` (its table excepted)."""
        w, cid = self.world, self.world.cid
        body = w.bodies[obj]
        w.move_body(obj, (pose.x, pose.y, pose.z), p.getQuaternionFromEuler((0, 0, pose.yaw)))
        lo, hi = p.getAABB(body, physicsClientId=cid)
        pad = gap
        near = {b for b, _ in (p.getOverlappingObjects([v - pad for v in lo], [v + pad for v in hi],
                                                       physicsClientId=cid) or ())}
        for name, other in w.bodies.items():
            if other not in near or name in (obj, table, "floor"):
                continue
            if p.getClosestPoints(body, other, gap, physicsClientId=cid):
                return name
        robot = w.robot
        if robot in near and p.getClosestPoints(body, robot, 0.0, physicsClientId=cid):
            return "robot"
        return None

    def base_hit(self, q: BaseConf) -> str | None:
        """The base alone, arm tucked: with a box in the hand the posture it arrives in is the
        stow's choice, checked with the box along the whole base path (plan-free-motion)."""
        w = self.world
        if w.held is None:
            return super().base_hit(q)
        held = w.held
        w.held = None
        w.move_body(held[0], PROBE_PARK, (0, 0, 0, 1))
        try:
            return super().base_hit(q)
        finally:
            w.held = held
            w.sync()

    # ------------------------------------------------------------ leaving a grasp
    def stow(self, base, rng: np.random.Generator) -> ArmTraj | Failed | None:
        """The arm's way out of a grasp or a placement to a posture to drive or reach from;
        None when it is in one already."""
        w = self.world
        start = tuple(w.arm)
        if start in STOWED:
            return None
        holding = w.held is not None
        fingers = w.fingers
        tcp = w.tcp_matrix(base, start)
        up = tcp.copy()
        up[2, 3] += LIFT if holding else APPROACH   # let go: the fingers clear the box's top
        back = np.eye(4)
        back[2, 3] = -APPROACH
        back = tcp @ back
        # Out of a grasp: the box lifted, else slid back along the approach; out of a
        # placement: the hand backed out the way it came, else raised off the box, else
        # either by only LIFT (how high the box came in from): at the edge of the reach a
        # box set down from the top leaves no room for the full back-out (clutter18-0-004:
        # 46 failed stows at 0.60 m from the shoulder, 0.93 m high).
        exits = (up, back) if holding else (back, up, _along(tcp, back, LIFT), _along(tcp, up, LIFT))
        ignore = (w.released,) if (w.released and not holding) else ()
        hit = self.cc.check(base, start, fingers=fingers, ignore=ignore)
        if hit:
            return Failed("stow-failed", f"the arm where it stands hits {hit}")
        for out in exits:
            first = self._straight_to(base, start, out, fingers, ignore)
            if not isinstance(first, str):
                break
        else:
            what = "lift " + w.held[0] if holding else "back out"
            return Failed("stow-failed", f"the arm cannot {what}: {first}")
        via = [start, first]
        # Then pull the hand in towards the shoulder and up, in a straight line, before the
        # joint-space move: straight from the grasp, the joints swing the hand sideways into
        # a pocket's walls (8 of 14 failed stows in rearrange-0-003 hit a wall at 5 %).
        pulled = self._pull_in(base, first, fingers)
        if pulled is not None:
            via.append(pulled)
        free = lambda c: self.cc.check(base, tuple(c), fingers=fingers) is None   # noqa: E731
        goals = CARRY if holding else (R.TUCKED,)
        last = "no posture"
        for i, goal in enumerate(goals):
            hit = self.cc.check(base, goal, fingers=fingers)
            if hit:
                last = f"posture {i} hits {hit}"
                continue
            path = self._free_path(np.array(via[-1]), np.array(goal), free, rng)
            if path is None:
                last = "no path to the posture"
                continue
            full = [tuple(via[0])] + [tuple(float(v) for v in c) for c in via[1:-1]] + \
                [tuple(float(v) for v in c) for c in path]
            return ArmTraj(tuple(full), sum(joint_distance(a, b) for a, b in zip(full, full[1:])))
        return Failed("stow-failed", f"no way to a posture to drive with: {last}")

    def _pull_in(self, base, arm, fingers: float) -> tuple | None:
        # Only the exit may touch the box just let go (validate ignores it on that edge).
        w = self.world
        tcp = w.tcp_matrix(base, arm)
        sx, sy = self.shoulder_xy(base)
        d = np.array([sx - tcp[0, 3], sy - tcp[1, 3]])
        n = float(np.linalg.norm(d))
        if n < 1e-6:
            return None
        target = tcp.copy()
        target[:2, 3] += PULL * d / n if n > PULL else 0.0
        target[2, 3] += RAISE
        got = self._straight_to(base, arm, target, fingers, ())
        return None if isinstance(got, str) else got

    def _straight_to(self, base, start, target: np.ndarray, fingers: float, ignore) -> tuple | str:
        """Joints reaching `target` from `start` along a free straight joint path, or why not."""
        inv_base = np.linalg.inv(base_matrix(base))
        local = inv_base @ target
        ik = self.world.ik
        # From the start first (the nearest solution); a short descent can stall at a limit,
        # then halfway first.
        res = ik.solve_once(local, start)
        if res is None:
            mid = target.copy()
            mid[:3, 3] = (target[:3, 3] + self.world.tcp_matrix(base, start)[:3, 3]) / 2
            half = ik.solve_once(inv_base @ mid, start)
            res = ik.solve_once(local, half.q) if half is not None else None
        if res is None:
            return "no joint solution"
        hit = self.cc.check(base, res.q, fingers=fingers, ignore=ignore)
        if hit:
            return hit
        free = lambda c: self.cc.check(base, tuple(c), fingers=fingers, ignore=ignore) is None   # noqa: E731
        if not edge_free(np.array(start), np.array(res.q), free, plain_diff, ARM_RES):
            return "the straight path"
        return tuple(res.q)

    def _free_path(self, a: np.ndarray, b: np.ndarray, free, rng) -> list | None:
        if edge_free(a, b, free, plain_diff, ARM_RES):
            return [a, b]
        up = np.array([a[0], -0.3, 0.0, -2.0, 0.0, 1.8, 0.785])
        path = via_path(a, b, (up, np.array(R.READY)), free, plain_diff, ARM_RES)
        if path is not None:
            return path
        lo, hi = np.array(self.world.model.lower), np.array(self.world.model.upper)
        path = rrt_connect(a, b, lambda: rng.uniform(lo, hi), free, plain_diff, ARM_RES,
                           step_size=6.0, rng=rng, max_iterations=150)
        return None if path is None else shortcut(path, free, plain_diff, ARM_RES, rng)

    # ------------------------------------------------------------ the motions, stow first
    @stream_method("plan-free-motion")
    def plan_free_motion(self, q_from: BaseConf, q_to: BaseConf, rng: np.random.Generator
                         ) -> BaseTraj | Failed:
        stow = self.stow(q_from.as_tuple(), rng)
        if isinstance(stow, Failed):
            return stow
        arm = stow.path[-1] if stow is not None else self.world.arm
        traj = self.base_path(q_from, q_to, arm, rng)
        if isinstance(traj, Failed) or stow is None:
            return traj
        return BaseTraj(traj.waypoints, traj.length + stow.length, stow)

    @stream_method("plan-arm-motion")
    def plan_arm_motion(self, q: BaseConf, arm_conf: ArmConf, rng: np.random.Generator
                        ) -> ArmTraj | Failed:
        base = q.as_tuple()
        stow = self.stow(base, rng)
        if isinstance(stow, Failed):
            return stow
        if stow is None:
            return self.arm_path(base, self.world.arm, arm_conf, rng)
        # One arm motion: the fingers stay as the box was let go (validate replays it so).
        traj = self.arm_path(base, stow.path[-1], arm_conf, rng, fingers=self.world.fingers)
        if isinstance(traj, Failed):
            return traj
        return ArmTraj(stow.path + traj.path[1:], stow.length + traj.length)


def _along(start: np.ndarray, end: np.ndarray, distance: float) -> np.ndarray:
    """The pose `distance` from `start` on the straight line to `end` (same orientation)."""
    out = end.copy()
    d = end[:3, 3] - start[:3, 3]
    n = float(np.linalg.norm(d))
    out[:3, 3] = start[:3, 3] + (d * (distance / n) if n > 1e-9 else 0.0)
    return out
