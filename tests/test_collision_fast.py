"""The collision checker's verdicts equal a plain reference on generated scenes.

The reference asks pybullet the straightforward way: joints set one call each, every
scene body queried with the whole robot (no broad phase), every self pair of the table
below queried without an AABB test. It lists every body in collision in the order the
checker looks at them, so the checker must name its first one (the link may differ: a
body touched by two links is named by either). Configurations: random ones and ones
within 1e-4..1e-2 of a contact (bisected between a free and a hit configuration), for
the arm, the arm carrying a box, the base with the arm tucked, and the free hand.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from treetamp.streams.pick import PickStreams, Failed
from treetamp.world import robot as R
from treetamp.world.collision import MARGIN, PENETRATION
from treetamp.world.generate import generate_scenes
from treetamp.world.kinematics import matrix_quat, quat_matrix
from treetamp.world.sim import World, yaw_quat
from treetamp.world.types import Direction

# The self pairs as first found by sampling (kept here so that pruning the checker's
# table shows up as a changed verdict, not as a silently changed reference).
REF_SELF_PAIRS = (
    (("base_footprint", "panda_link0", "panda_link1"),
     ("panda_link4", "panda_link5", "panda_link6", "panda_link7", "panda_hand",
      "panda_leftfinger", "panda_rightfinger")),
    (("panda_link2",), ("panda_link5", "panda_link6", "panda_link7", "panda_hand",
                        "panda_leftfinger", "panda_rightfinger")),
    (("panda_link3",), ("panda_hand", "panda_leftfinger", "panda_rightfinger")),
)
FLOOR_REACHING = (-0.48, 1.75, -0.18, -1.41, 2.36, 2.56, 0.2)     # hand 5 cm below the floor top
OFFSETS = (-1e-2, -1e-3, -1e-4, 1e-4, 1e-3, 1e-2)     # fractions of a segment past a contact


# ------------------------------------------------------------------ the reference
def _set_robot_plainly(w: World, base, arm, fingers) -> None:
    x, y, yaw = base
    p.resetBasePositionAndOrientation(w.robot, (x, y, 0.0), yaw_quat(yaw), physicsClientId=w.cid)
    for j, v in zip(w.model.arm_joints, arm):
        p.resetJointState(w.robot, j, v, physicsClientId=w.cid)
    if fingers is not None:
        for j in w.model.finger_joints:
            p.resetJointState(w.robot, j, fingers, physicsClientId=w.cid)
    w._sim_robot = None      # moved behind set_robot's back: it must not trust its memory


def ref_hits(w: World, base, arm, ignore=(), fingers=None, self_check=True) -> list[str]:
    """Every body in collision ('robot' for the held box against the arm, 'self'), in order."""
    cid, rb = w.cid, w.robot
    _set_robot_plainly(w, base, arm, fingers)
    w.place_held(base, arm)
    held = w.held[0] if w.held is not None else None
    out = []
    for name, body in w.bodies.items():
        if name == held or name in ignore:
            continue
        pts = p.getClosestPoints(rb, body, MARGIN, physicsClientId=cid)
        if any(not (name == "floor" and pt[3] in (-1, 0)) for pt in pts):
            out.append(name)
    if held is not None:
        hb = w.bodies[held]
        for name, body in w.bodies.items():
            if name == held or name in ignore:
                continue
            if any(pt[8] < -PENETRATION for pt in p.getClosestPoints(hb, body, 0.0, physicsClientId=cid)):
                out.append(name)
        grip = set(w.model.hand_links)
        if any(pt[8] < -PENETRATION and pt[4] not in grip
               for pt in p.getClosestPoints(hb, rb, 0.0, physicsClientId=cid)):
            out.append("robot")
    if self_check:
        index = {"base_footprint": -1, **{n: i for i, n in enumerate(w.model.link_names)}}
        for left, right in REF_SELF_PAIRS:
            for a in left:
                for b in right:
                    if p.getClosestPoints(rb, rb, 0.0, linkIndexA=index[a], linkIndexB=index[b],
                                          physicsClientId=cid):
                        out.append("self")
    return out


def ref_gripper(w: World, tcp: np.ndarray, ignore=()) -> list[str]:
    hand = tcp @ w.collision._tcp_in_hand_inv
    p.resetBasePositionAndOrientation(w.probe, tuple(hand[:3, 3]), matrix_quat(hand[:3, :3]),
                                      physicsClientId=w.cid)
    out = [name for name, body in w.bodies.items() if name not in ignore
           and p.getClosestPoints(w.probe, body, MARGIN, physicsClientId=w.cid)]
    p.resetBasePositionAndOrientation(w.probe, (0, 0, -5.0), (0, 0, 0, 1), physicsClientId=w.cid)
    return out


# ------------------------------------------------------------------ comparing
class Tally:
    def __init__(self) -> None:
        self.n = self.hit = self.two = 0
        self.firsts: dict[str, int] = {}

    def agree(self, verdict: str | None, ref: list[str], what: str) -> None:
        self.n += 1
        if not ref:
            assert verdict is None, f"{what}: checker says {verdict!r}, reference says free"
            return
        self.hit += 1
        self.two += len(set(ref)) > 1
        first = ref[0] if ref[0] in ("self", "robot", "floor") else "scene body"
        self.firsts[first] = self.firsts.get(first, 0) + 1
        assert verdict is not None, f"{what}: checker says free, reference hits {ref}"
        body = verdict.split(" (")[0]
        if body == "self":
            assert ref[0] == "self", f"{what}: checker {verdict!r}, reference {ref}"
        else:
            assert body == ref[0] or (body in ref and len(set(ref)) > 1), \
                f"{what}: checker {verdict!r}, reference {ref}"


def _boundary(hit, a, b, steps: int = 14) -> list:
    """Points just either side of the first contact on the segment a (free) -> b (hit)."""
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if hit(a + mid * (b - a)) else (mid, hi)
    return [a + min(1.0, max(0.0, hi + d)) * (b - a) for d in OFFSETS]


def _near_table_base(spec, rng) -> np.ndarray:
    t = spec.tables[rng.integers(len(spec.tables))]
    side = rng.integers(4)
    normal = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)][side], dtype=float)
    half = np.array(t.size[:2]) / 2
    along = np.array([-normal[1], normal[0]])
    gap = rng.uniform(0.2, 0.6)
    xy = np.array(t.center) + normal * (abs(normal) @ half + gap) + along * rng.uniform(-1, 1) * (abs(along) @ half)
    yaw = math.atan2(-normal[1], -normal[0]) + rng.uniform(-0.6, 0.6)
    return np.array([xy[0], xy[1], yaw])


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return quat_matrix(q / np.linalg.norm(q))


def _exercise(w: World, rng, tallies: dict[str, Tally], n: int) -> None:
    cc, spec = w.collision, w.spec
    lo, hi = np.array(w.model.lower), np.array(w.model.upper)
    target = spec.target

    def arm_case(base, q, ignore, fingers, self_check, kind):
        q = tuple(float(v) for v in q)
        verdict = cc.check(tuple(base), q, ignore=ignore, fingers=fingers, self_check=self_check)
        tallies[kind].agree(verdict, ref_hits(w, tuple(base), q, ignore, fingers, self_check), kind)
        return bool(verdict)

    # The arm (and, second round, the arm carrying the target) from bases by the tables.
    token = w.save()
    for kind in ("arm", "held"):
        for i in range(n // 10):
            # One in three far from all furniture: the arm meets only itself and the floor.
            base = _near_table_base(spec, rng) if i % 3 else np.array([15.0, 15.0, rng.uniform(-3, 3)])
            ignore = (target,) if rng.random() < 0.3 else ()
            fingers = (None, R.FINGER_OPEN, float(rng.uniform(0, R.FINGER_OPEN)))[rng.integers(3)]
            self_check = rng.random() < 0.7
            qs = [rng.uniform(lo, hi) for _ in range(10)]
            if i % 3 == 0:
                for k in range(0, 10, 2):      # round a pose whose hand reaches down to the floor
                    qs[k] = np.clip(np.array(FLOOR_REACHING) + rng.normal(0, 0.3, 7), lo, hi)
            hits = [arm_case(base, q, ignore, fingers, self_check, kind) for q in qs]
            free = [q for q, h in zip(qs, hits) if not h]
            bad = [q for q, h in zip(qs, hits) if h]
            if free and bad:
                hit = lambda q: bool(ref_hits(w, tuple(base), tuple(q), ignore, fingers, self_check))  # noqa: E731
                for q in _boundary(hit, free[0], bad[0]):
                    arm_case(base, q, ignore, fingers, self_check, kind)
        if kind == "arm":
            g = next((g for d in (Direction.PZ, Direction.PX, Direction.NX, Direction.PY, Direction.NY)
                      if not isinstance(g := PickStreams(w).grasp(target, d), Failed)), None)
            if g is None:
                return
            w.attach(target, g)
    w.restore(token)

    # The base with the arm tucked, anywhere round the tables.
    xs = [t.center[0] for t in spec.tables] + [spec.robot_base[0]]
    ys = [t.center[1] for t in spec.tables] + [spec.robot_base[1]]
    box_lo, box_hi = np.array([min(xs) - 1.5, min(ys) - 1.5, -math.pi]), np.array([max(xs) + 1.5, max(ys) + 1.5, math.pi])
    bases = [rng.uniform(box_lo, box_hi) for _ in range(n)]
    hits = []
    for b in bases:
        verdict = cc.base_check(tuple(b))
        tallies["base"].agree(verdict, ref_hits(w, tuple(b), R.TUCKED, self_check=False), "base")
        hits.append(bool(verdict))
    free = [b for b, h in zip(bases, hits) if not h]
    bad = [b for b, h in zip(bases, hits) if h]
    for a, b in zip(free[: n // 20], bad[: n // 20]):
        for c in _boundary(lambda c: bool(ref_hits(w, tuple(c), R.TUCKED, self_check=False)), a, b):
            tallies["base"].agree(cc.base_check(tuple(c)), ref_hits(w, tuple(c), R.TUCKED, self_check=False), "base")

    # The free hand round every box (target ignored half the time).
    def hand(pos, rot):
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = rot, pos
        return t
    for _ in range(n // 10):
        box = spec.boxes[rng.integers(len(spec.boxes))]
        centre = np.array(w.object_matrix(box.name)[:3, 3])
        ignore = (box.name,) if rng.random() < 0.5 else ()
        rot = _random_rotation(rng)
        pts = [centre + rng.uniform(-0.25, 0.25, 3) for _ in range(6)]
        hits = []
        for q in pts:
            verdict = cc.gripper_check(hand(q, rot), ignore)
            tallies["gripper"].agree(verdict, ref_gripper(w, hand(q, rot), ignore), "gripper")
            hits.append(bool(verdict))
        free = [q for q, h in zip(pts, hits) if not h]
        bad = [q for q, h in zip(pts, hits) if h]
        if free and bad:
            for q in _boundary(lambda q: bool(ref_gripper(w, hand(q, rot), ignore)), free[0], bad[0]):
                tallies["gripper"].agree(cc.gripper_check(hand(q, rot), ignore),
                                         ref_gripper(w, hand(q, rot), ignore), "gripper")


@pytest.mark.parametrize("family", ["open", "blocked", "cluttered"])
def test_fast_checker_agrees_with_plain_reference(family):
    rng = np.random.default_rng(14)
    tallies = {k: Tally() for k in ("arm", "held", "base", "gripper")}
    for spec in generate_scenes(family, 2, seed=5):
        w = World(spec)
        try:
            _exercise(w, rng, tallies, n=200)
        finally:
            w.close()
    summary = {k: (t.n, t.hit, t.two, t.firsts) for k, t in tallies.items()}
    print(family, "configurations (n, in collision, two bodies at once):", summary)
    for k, t in tallies.items():
        assert t.n >= 100 and 0 < t.hit < t.n, (k, summary)


def _sim_state(w: World):
    (x, y, _), quat = p.getBasePositionAndOrientation(w.robot, physicsClientId=w.cid)
    joints = w.model.arm_joints + w.model.finger_joints
    return (x, y, quat), tuple(st[0] for st in p.getJointStates(w.robot, joints, physicsClientId=w.cid))


def test_set_robot_skips_only_resets_that_change_nothing():
    """set_robot remembers what it set; whatever mix of calls, the simulator is where asked."""
    w = World(generate_scenes("cluttered", 1, seed=5)[0])
    try:
        rng = np.random.default_rng(3)
        lo, hi = np.array(w.model.lower), np.array(w.model.upper)
        bases = [tuple(rng.uniform(-1, 1, 3)) for _ in range(3)]
        arms = [R.TUCKED, R.READY] + [tuple(rng.uniform(lo, hi)) for _ in range(2)]
        fingers = None
        for _ in range(300):
            base, arm = bases[rng.integers(3)], arms[rng.integers(4)]
            f = (None, 0.0, 0.02, R.FINGER_OPEN)[rng.integers(4)]
            how = rng.integers(4)
            if how == 0:
                w.set_robot(base, arm, f)
            elif how == 1:
                w.collision.check(base, arm, fingers=f, self_check=bool(rng.integers(2)))
            elif how == 2:
                w.collision.base_check(base)
                arm, f = R.TUCKED, None
            else:
                w.sync()
                base, arm, f = w.base, w.arm, w.fingers
            fingers = fingers if f is None else f
            want = [base[0], base[1], *yaw_quat(base[2]), *arm] + ([fingers] * 2 if fingers is not None else [])
            pos, joints = _sim_state(w)
            got = [pos[0], pos[1], *pos[2], *joints[:7]] + (list(joints[7:]) if fingers is not None else [])
            assert np.allclose(got, want, atol=1e-9)
    finally:
        w.close()
