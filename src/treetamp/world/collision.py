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
import math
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
_TUCKED: dict[str, Box | None] = {}     # robot URDF path -> _tucked_bounds


@functools.lru_cache(maxsize=4)
def _tcp_in_hand_inv(urdf_text: str) -> np.ndarray:
    return np.linalg.inv(ArmChain(urdf_text, R.TCP_LINK, "panda_hand").tip)


def _union(boxes: Iterable[Box]) -> Box:
    # Plain comparisons: a quarter of the cost of min/max over zipped tuples.
    lo0 = lo1 = lo2 = math.inf
    hi0 = hi1 = hi2 = -math.inf
    for (a, b, c), (d, e, f) in boxes:
        if a < lo0:
            lo0 = a
        if b < lo1:
            lo1 = b
        if c < lo2:
            lo2 = c
        if d > hi0:
            hi0 = d
        if e > hi1:
            hi1 = e
        if f > hi2:
            hi2 = f
    return (lo0, lo1, lo2), (hi0, hi1, hi2)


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
        self.off_floor = tuple(l for l in self.robot_links if l not in self.on_floor)
        self.off_hand = tuple(l for l in self.robot_links if l not in self.gripper)
        # Tool point in the hand frame, from the URDF, inverted once for the probe.
        self._tcp_in_hand_inv = _tcp_in_hand_inv(world.urdf_text)
        self._link_aabbs: dict[int, Box] = {}

    # ------------------------------------------------------------ pieces
    def _robot_aabb(self) -> Box:
        """Union AABB of the robot, and each link's AABB (kept for the narrow phases)."""
        rb, cid, get = self.world.robot, self.cid, p.getAABB
        boxes = {link: get(rb, link, cid) for link in self.robot_links}   # positional: ~10 % faster
        self._link_aabbs = boxes
        return _union(boxes.values())

    def _near_bodies(self, lo, hi, pad: float) -> set[int]:
        """Bodies whose AABB overlaps the given box grown by pad (broad phase)."""
        hits = p.getOverlappingObjects((lo[0] - pad, lo[1] - pad, lo[2] - pad),
                                       (hi[0] + pad, hi[1] + pad, hi[2] + pad), self.cid) or ()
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
        links = self.off_floor if name == "floor" else self.robot_links   # the footprint stands on it
        body_box = p.getAABB(body, -1, cid)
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
        for link in self._links_near(self._link_aabbs, held_box, 0.0, self.off_hand):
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
        held = w.held[0] if w.held is not None else None
        if (not self_check and held is None and tuple(arm) == R.TUCKED
                and (fingers is None or 0.0 <= fingers <= R.FINGER_OPEN)):
            tucked = self._tucked_bounds()
            if tucked is not None:
                w.set_robot(base, arm, fingers)
                return self._tucked_check(base, tucked, ignore)
        w.set_robot(base, arm, fingers)
        w.place_held(base, arm)
        ignore = frozenset(ignore)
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
            boxes = {link: p.getAABB(probe, link, cid) for link in self.probe_links}
            near = self._near_bodies(*_union(boxes.values()), margin)
            for name, body in w.bodies.items():
                if body not in near or name in ignore:
                    continue
                body_box = p.getAABB(body, -1, cid)
                for link in self._links_near(boxes, body_box, margin, self.probe_links):
                    if p.getClosestPoints(probe, body, margin, linkIndexA=link, physicsClientId=cid):
                        return name
            return None
        finally:
            p.resetBasePositionAndOrientation(probe, PROBE_PARK, (0, 0, 0, 1), physicsClientId=cid)

    # ------------------------------------------------------------ driving (arm tucked)
    def _tucked_bounds(self) -> Box | None:
        """Box in the base frame round the robot with its arm tucked, whatever the fingers do,
        or None if the tucked arm comes near the floor (then the general test is used).

        Measured once per robot file in pybullet (at both finger ends: a finger sliding
        between them stays inside the union of the two). Costs a few resets, so it is done on
        first use, and the fingers are put back."""
        m = self.world.model
        if m.urdf in _TUCKED:
            return _TUCKED[m.urdf]
        w, rb, cid = self.world, self.world.robot, self.cid
        fingers = p.getJointState(rb, m.finger_joints[0], physicsClientId=cid)[0]
        boxes = []
        for f in (0.0, R.FINGER_OPEN, fingers):       # the last one puts the fingers back
            w.set_robot((0.0, 0.0, 0.0), R.TUCKED, f)
            boxes += [(link, p.getAABB(rb, link, cid)) for link in self.robot_links]
        lowest = min(box[0][2] for link, box in boxes if link not in self.on_floor)
        # The base only turns about z at z = 0, so heights hold at every base pose.
        _TUCKED[m.urdf] = _union(box for _, box in boxes) if lowest > 2 * self.margin else None
        return _TUCKED[m.urdf]

    def _tucked_check(self, base, tucked: Box, ignore: Iterable[str]) -> str | None:
        """The robot (already set) at a base pose with the arm tucked: one broad-phase query
        with the turned box instead of one AABB per link; the floor is skipped (only the
        footprint and the mount reach it, and they stand on it); a near body gets the same
        whole-robot query as in the general test, so it names the same link."""
        w, rb, cid, margin = self.world, self.world.robot, self.cid, self.margin
        (xl, yl, zl), (xh, yh, zh) = tucked
        x, y, yaw = base
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        mx, my, hx, hy = (xl + xh) / 2, (yl + yh) / 2, (xh - xl) / 2, (yh - yl) / 2
        cx = x + math.cos(yaw) * mx - math.sin(yaw) * my
        cy = y + math.sin(yaw) * mx + math.cos(yaw) * my
        ex, ey = c * hx + s * hy + margin, s * hx + c * hy + margin
        near = p.getOverlappingObjects((cx - ex, cy - ey, zl - margin), (cx + ex, cy + ey, zh + margin), cid) or ()
        near = {b for b, _ in near}
        for name, body in w.bodies.items():
            if body not in near or name == "floor" or name in ignore:
                continue
            pts = p.getClosestPoints(rb, body, margin, physicsClientId=cid)
            if pts:
                return f"{name} ({w.model.link_name(pts[0][3])})"
        return None

    def base_check(self, base, ignore: Iterable[str] = ()) -> str | None:
        """The robot at a base pose with the arm tucked (how it drives).

        The full robot, not the footprint alone: the tucked arm stays inside the footprint's
        outline but rises above it, under a shelf or a box overhanging a table edge. The
        per-link AABB test already gives the arm links no narrow phase where nothing is near."""
        return self.check(base, R.TUCKED, ignore=ignore, self_check=False)
