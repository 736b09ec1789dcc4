"""Collision tests of robot configurations against the scene, with pybullet's real geometry.

A robot configuration = base pose + 7 arm joints + finger opening (+ the held object,
carried with the hand). A test returns None when free, else a short text naming the
body that is hit and the robot link that hits it, e.g. "table1 (panda_hand)".

Robot links must stay `margin` away from furniture. The held object and boxes may
touch (a box resting on its table has distance 0), so for them only real penetration
counts.

Cost (issue 14): a check is a handful of pybullet calls, each ~1-8 us, so the work is in
how few are made. One getOverlappingObjects with the robot's AABB names the scene bodies
that can be near; then only the (robot link, body) pairs whose AABBs overlap get a narrow
phase, one link at a time. pybullet's AABBs bound each shape grown by its collision margin,
which is the geometry getClosestPoints measures, so AABBs apart by more than the query
distance cannot give a contact: every skip is exact, and verdicts equal those of querying
every body with the whole robot (tests/test_collision_fast.py compares the two).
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


Box = tuple[tuple[float, float, float], tuple[float, float, float]]


@functools.lru_cache(maxsize=4)
def _tcp_in_hand_inv(urdf_text: str) -> np.ndarray:
    return np.linalg.inv(ArmChain(urdf_text, R.TCP_LINK, "panda_hand").tip)


def _union(boxes: Iterable[Box]) -> Box:
    los, his = zip(*boxes)
    return tuple(map(min, zip(*los))), tuple(map(max, zip(*his)))


def _geometry_links(cid: int, body: int) -> tuple[int, ...]:
    """Links (-1 = root) that have a collision shape: the others (panda_link8, the tool
    point) can never touch anything, so their AABBs are not even asked for."""
    n = p.getNumJoints(body, physicsClientId=cid)
    return tuple(l for l in range(-1, n) if p.getCollisionShapeData(body, l, physicsClientId=cid))


class CollisionChecker:
    def __init__(self, world, margin: float = MARGIN) -> None:
        self.world = world
        self.cid = world.cid
        self.margin = margin
        m = world.model
        index = {"base_footprint": -1, **{n: i for i, n in enumerate(m.link_names)}}
        self.self_pairs = tuple((index[a], index[b]) for left, right in _SELF_PAIRS
                                for a in left for b in right)
        self.robot_links = _geometry_links(self.cid, world.robot)
        self.probe_links = _geometry_links(self.cid, world.probe)
        self.gripper = frozenset(m.hand_links)
        # Links that stand on the floor by construction (the footprint and the arm's mount).
        self.on_floor = frozenset((-1, index["panda_link0"]))
        # Tool point in the hand frame, from the URDF, inverted once for the probe.
        self._tcp_in_hand_inv = _tcp_in_hand_inv(world.urdf_text)
        self._link_aabbs: dict[int, Box] = {}

    # ------------------------------------------------------------ pieces
    def _robot_aabb(self) -> Box:
        """Union AABB of the robot, and each link's AABB (kept for the narrow phases)."""
        rb, cid = self.world.robot, self.cid
        boxes = {link: p.getAABB(rb, link, physicsClientId=cid) for link in self.robot_links}
        self._link_aabbs = boxes
        return _union(boxes.values())

    def _near_bodies(self, lo, hi, pad: float) -> set[int]:
        """Bodies whose AABB overlaps the given box grown by pad (broad phase)."""
        lo = [v - pad for v in lo]
        hi = [v + pad for v in hi]
        hits = p.getOverlappingObjects(lo, hi, physicsClientId=self.cid) or ()
        return {b for b, _ in hits}

    @staticmethod
    def _links_near(boxes, body_box: Box, pad: float, links: Iterable[int]) -> list[int]:
        """Those of `links` whose AABB comes within pad of body_box (link order kept, so the
        link named in a verdict is the one pybullet's whole-body query names first)."""
        (blo0, blo1, blo2), (bhi0, bhi1, bhi2) = body_box
        out = []
        for link in links:
            (lo0, lo1, lo2), (hi0, hi1, hi2) = boxes[link]
            if (lo0 - pad <= bhi0 and blo0 <= hi0 + pad and lo1 - pad <= bhi1 and blo1 <= hi1 + pad
                    and lo2 - pad <= bhi2 and blo2 <= hi2 + pad):
                out.append(link)
        return out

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
        """Robot links within margin of a body, asked one link at a time: a single-link query
        costs about half a whole-robot one, and most bodies are near one or two links."""
        rb, cid, margin = self.world.robot, self.cid, self.margin
        links = self.robot_links
        if name == "floor":
            links = [l for l in links if l not in self.on_floor]   # the footprint stands on it
        body_box = p.getAABB(body, physicsClientId=cid)
        for link in self._links_near(self._link_aabbs, body_box, margin, links):
            if p.getClosestPoints(rb, body, margin, linkIndexA=link, physicsClientId=cid):
                return f"{name} ({self.world.model.link_name(link)})"
        return None

    def _held_vs(self, held: str, body: int, name: str) -> str | None:
        hb = self.world.bodies[held]
        for pt in p.getClosestPoints(hb, body, 0.0, physicsClientId=self.cid):
            if pt[8] < -PENETRATION:
                return f"{name} (held {held})"
        return None

    def _held_vs_robot(self, held: str, held_box: Box) -> str | None:
        """The held object against the robot's links other than the hand that holds it."""
        hb, rb, cid = self.world.bodies[held], self.world.robot, self.cid
        links = [l for l in self.robot_links if l not in self.gripper]
        for link in self._links_near(self._link_aabbs, held_box, 0.0, links):
            for pt in p.getClosestPoints(hb, rb, 0.0, linkIndexB=link, physicsClientId=cid):
                if pt[8] < -PENETRATION:
                    return f"robot (held {held})"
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
        ignore = frozenset(ignore)
        held = w.held[0] if w.held is not None else None
        lo, hi = self._robot_aabb()
        near = self._near_bodies(lo, hi, self.margin)
        for name, body in w.bodies.items():
            if body not in near or name == held or name in ignore:
                continue
            hit = self._robot_vs(body, name)
            if hit:
                return hit
        if held is not None:
            hb = w.bodies[held]
            held_box = p.getAABB(hb, physicsClientId=self.cid)
            near_h = self._near_bodies(*held_box, 0.0)
            for name, body in w.bodies.items():
                if body not in near_h or name == held or name in ignore:
                    continue
                hit = self._held_vs(held, body, name)
                if hit:
                    return hit
            hit = self._held_vs_robot(held, held_box)
            if hit:
                return hit
        if self_check:
            return self.self_collision()
        return None

    def gripper_check(self, tcp: np.ndarray, ignore: Iterable[str] = ()) -> str | None:
        """The free-floating hand (fingers open) with its tool point at a world pose."""
        w = self.world
        cid, probe, margin = self.cid, w.probe, self.margin
        w.counters.collision_checks += 1
        hand = tcp @ self._tcp_in_hand_inv
        p.resetBasePositionAndOrientation(probe, tuple(hand[:3, 3]), matrix_quat(hand[:3, :3]),
                                          physicsClientId=cid)
        try:
            boxes = {link: p.getAABB(probe, link, physicsClientId=cid) for link in self.probe_links}
            near = self._near_bodies(*_union(boxes.values()), margin)
            for name, body in w.bodies.items():
                if body not in near or name in ignore:
                    continue
                body_box = p.getAABB(body, physicsClientId=cid)
                for link in self._links_near(boxes, body_box, margin, self.probe_links):
                    if p.getClosestPoints(probe, body, margin, linkIndexA=link, physicsClientId=cid):
                        return name
            return None
        finally:
            p.resetBasePositionAndOrientation(probe, PROBE_PARK, (0, 0, 0, 1), physicsClientId=cid)

    def base_check(self, base, ignore: Iterable[str] = ()) -> str | None:
        """The robot at a base pose with the arm tucked (how it drives).

        The full robot, not the footprint alone: the tucked arm stays inside the footprint's
        outline but rises above it, under a shelf or a box overhanging a table edge. The
        per-link AABB test already gives the arm links no narrow phase where nothing is near."""
        return self.check(base, R.TUCKED, ignore=ignore, self_check=False)
