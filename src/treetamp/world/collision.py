"""Collision tests of robot configurations against the scene, with pybullet's real geometry.

A robot configuration = base pose + 7 arm joints + finger opening (+ the held object,
carried with the hand). A test returns None when free, else a short text naming the
body that is hit and the robot link that hits it, e.g. "table1 (panda_hand)".

Robot links must stay `margin` away from furniture. The held object and boxes may
touch (a box resting on its table has distance 0), so for them only real penetration
counts. Bodies whose AABB is far from the robot's are skipped before the narrow phase.
"""
from __future__ import annotations

import functools
from typing import Iterable

import numpy as np
import pybullet as p

from treetamp.world import robot as R
from treetamp.world.kinematics import ArmChain, matrix_quat

PROBE_PARK = (0.0, 0.0, -5.0)     # where the free-floating hand waits, far below the floor

MARGIN = 0.003           # m of clearance the robot keeps from everything
PENETRATION = 1e-3       # m: deeper contact of a held box counts as collision

# Link pairs that can meet without being neighbours (found by sampling the joint space:
# adjacent links and pairs that touch at every configuration are left out).
_SELF_PAIRS = (
    (("base_footprint", "panda_link0", "panda_link1"),
     ("panda_link4", "panda_link5", "panda_link6", "panda_link7", "panda_hand",
      "panda_leftfinger", "panda_rightfinger")),
    (("panda_link2",), ("panda_link5", "panda_link6", "panda_link7", "panda_hand",
                        "panda_leftfinger", "panda_rightfinger")),
    (("panda_link3",), ("panda_hand", "panda_leftfinger", "panda_rightfinger")),
)


@functools.lru_cache(maxsize=4)
def _tcp_in_hand_inv(urdf_text: str) -> np.ndarray:
    return np.linalg.inv(ArmChain(urdf_text, R.TCP_LINK, "panda_hand").tip)


class CollisionChecker:
    def __init__(self, world, margin: float = MARGIN) -> None:
        self.world = world
        self.cid = world.cid
        self.margin = margin
        m = world.model
        index = {"base_footprint": -1, **{n: i for i, n in enumerate(m.link_names)}}
        self.self_pairs = tuple((index[a], index[b]) for left, right in _SELF_PAIRS
                                for a in left for b in right)
        self.robot_links = tuple([-1] + list(range(len(m.link_names))))
        self.gripper = frozenset(m.hand_links)
        # Tool point in the hand frame, from the URDF, inverted once for the probe.
        self._tcp_in_hand_inv = _tcp_in_hand_inv(world.urdf_text)

    # ------------------------------------------------------------ pieces
    def _robot_aabb(self):
        """Union AABB of the robot, and each link's AABB (kept for the self-collision test)."""
        boxes = {link: p.getAABB(self.world.robot, link, physicsClientId=self.cid)
                 for link in self.robot_links}
        self._link_aabbs = boxes
        lo = [min(b[0][k] for b in boxes.values()) for k in range(3)]
        hi = [max(b[1][k] for b in boxes.values()) for k in range(3)]
        return lo, hi

    def _near_bodies(self, lo, hi, pad: float) -> set[int]:
        """Bodies whose AABB overlaps the given box grown by pad (broad phase)."""
        lo = [v - pad for v in lo]
        hi = [v + pad for v in hi]
        hits = p.getOverlappingObjects(lo, hi, physicsClientId=self.cid) or ()
        return {b for b, _ in hits}

    def self_collision(self) -> str | None:
        """Self-collision at the current simulated configuration (after _robot_aabb)."""
        rb, cid = self.world.robot, self.cid
        boxes = self._link_aabbs
        for a, b in self.self_pairs:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            if (alo[0] > bhi[0] or blo[0] > ahi[0] or alo[1] > bhi[1] or blo[1] > ahi[1]
                    or alo[2] > bhi[2] or blo[2] > ahi[2]):
                continue              # AABBs apart: no need for the narrow phase
            if p.getClosestPoints(rb, rb, 0.0, linkIndexA=a, linkIndexB=b, physicsClientId=cid):
                m = self.world.model
                return f"self ({m.link_name(a)}, {m.link_name(b)})"
        return None

    def _robot_vs(self, body: int, name: str) -> str | None:
        pts = p.getClosestPoints(self.world.robot, body, self.margin, physicsClientId=self.cid)
        for pt in pts:
            link = pt[3]
            if name == "floor" and link in (-1, 0):
                continue              # the footprint stands on the floor
            return f"{name} ({self.world.model.link_name(link)})"
        return None

    def _held_vs(self, held: str, body: int, name: str) -> str | None:
        hb = self.world.bodies[held]
        for pt in p.getClosestPoints(hb, body, 0.0, physicsClientId=self.cid):
            if body == self.world.robot and pt[4] in self.gripper:
                continue              # the hand holds it
            if pt[8] < -PENETRATION:
                return f"{name} (held {held})"
        return None

    # ------------------------------------------------------------ the test
    def check(self, base, arm, ignore: Iterable[str] = (), fingers: float | None = None,
              self_check: bool = True) -> str | None:
        """Collision at a configuration: None if free, else 'BODY (LINK)'.

        `ignore` names bodies the robot may touch (the target at the grasp). The held
        object moves with the hand and is checked too. Leaves the robot at this conf;
        call world.sync() to go back to the logical state."""
        w = self.world
        w.counters.collision_checks += 1
        w.set_robot(base, arm, fingers)
        w.place_held(base, arm)
        skip = set(ignore)
        held = w.held[0] if w.held is not None else None
        if held is not None:
            skip.add(held)
        lo, hi = self._robot_aabb()
        near = self._near_bodies(lo, hi, self.margin)
        for name, body in w.bodies.items():
            if name in skip or body not in near:
                continue
            hit = self._robot_vs(body, name)
            if hit:
                return hit
        if held is not None:
            hb = w.bodies[held]
            a, b = p.getAABB(hb, physicsClientId=self.cid)
            near_h = self._near_bodies(a, b, 0.0)
            for name, body in w.bodies.items():
                if name == held or name in ignore or body not in near_h:
                    continue
                hit = self._held_vs(held, body, name)
                if hit:
                    return hit
            hit = self._held_vs(held, w.robot, "robot")
            if hit:
                return hit
        if self_check:
            return self.self_collision()
        return None

    def gripper_check(self, tcp: np.ndarray, ignore: Iterable[str] = ()) -> str | None:
        """The free-floating hand (fingers open) with its tool point at a world pose."""
        w = self.world
        w.counters.collision_checks += 1
        hand = tcp @ self._tcp_in_hand_inv
        p.resetBasePositionAndOrientation(w.probe, tuple(hand[:3, 3]), matrix_quat(hand[:3, :3]),
                                          physicsClientId=self.cid)
        try:
            n = p.getNumJoints(w.probe, physicsClientId=self.cid)
            boxes = [p.getAABB(w.probe, link, physicsClientId=self.cid) for link in range(-1, n)]
            lo = [min(b[0][k] for b in boxes) for k in range(3)]
            hi = [max(b[1][k] for b in boxes) for k in range(3)]
            near = self._near_bodies(lo, hi, self.margin)
            for name, body in w.bodies.items():
                if name in ignore or body not in near:
                    continue
                if p.getClosestPoints(w.probe, body, self.margin, physicsClientId=self.cid):
                    return name
            return None
        finally:
            p.resetBasePositionAndOrientation(w.probe, PROBE_PARK, (0, 0, 0, 1), physicsClientId=self.cid)

    def base_check(self, base, ignore: Iterable[str] = ()) -> str | None:
        """The robot at a base pose with the arm tucked (how it drives)."""
        return self.check(base, R.TUCKED, ignore=ignore, self_check=False)
