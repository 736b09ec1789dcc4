"""Labels from the simulator (DESIGN §7): run the real grasp, base, IK and collision streams.

For every box of a scene (each one a target: the goal plays no part in the labels) and each
of the five directions:

- direction label: 1 when some base position gives a collision-free grasp (the
  sample-grasp-direction, sample-grasp, sample-base-position and inverse-kinematics streams
  all succeed). `RANDOM_BASES` uniform seeds are tried first; if none succeeds, a
  deterministic sweep over a grid of [0,1]^3 (`SWEEP`, early exit on the first success)
  makes an "infeasible" label trustworthy; if that fails too, a dense stratified sweep
  (`DENSE_SWEEP`: 8 radii x 16 angles x 3 yaws of the base ring = 384 seeds, in a fixed
  shuffled order, early exit) with its own generator, each base given `DENSE_IK_TRIES` IK
  calls (each with the stream's random restarts). Bases out of the arm's reach are rejected
  without the collision check (the IK stream's own first test would reject them anyway).
- base labels: each random seed (and each swept seed) with whether sample-base-position and
  inverse-kinematics succeed from there, and the features the base network sees.

Everything is deterministic for a (scene, label seed): the generators are seeded from the
scene name, the box and the direction.
"""
from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass

import numpy as np

from treetamp.engine.kinds import Failed
from treetamp.heuristics import features as F
from treetamp.heuristics import reach as RC
from treetamp.world.types import DIRECTIONS

RANDOM_BASES = 6
# 3 radii x 5 angles x 2 yaws; after the random seeds, so 36 bases in all for a 0 label.
SWEEP = tuple(itertools.product((0.2, 0.5, 0.8), (0.1, 0.3, 0.5, 0.7, 0.9), (0.3, 0.7)))
def _dense_sweep() -> tuple[tuple[float, float, float], ...]:
    grid = list(itertools.product((np.arange(8) + 0.5) / 8, (np.arange(16) + 0.5) / 16, (1 / 6, 0.5, 5 / 6)))
    order = np.random.default_rng(20240501).permutation(len(grid))   # fixed: coarse coverage early
    return tuple(tuple(float(v) for v in grid[i]) for i in order)


DENSE_SWEEP = _dense_sweep()
DENSE_IK_TRIES = 2
# The model-free search of every 0 label (`datagen --search-zeros`): uniform ring seeds, early
# exit. 3 000 x 3 found 5 of 124 held-out distractors zeros feasible that the 384 x 2 sweep and
# the model rechecks had missed (most through 1-2 free bases in 1 000).
SEARCH_SEEDS = 3000
SEARCH_IK_TRIES = 3
LABEL_VERSION = 2
# Why a direction label is 0 (or 1): kept for analysis. "covered": another box stands on the
# target, and the planner never picks a box that is not clear (data/stack_domain.pddl), so no
# direction is feasible however the hand would fit (appended: older shards keep their codes).
REASONS = ("ok", "geometry", "grasp", "base", "ik", "covered")


def unproven_zeros(direction: np.ndarray, reason: np.ndarray) -> np.ndarray:
    """Mask of the 0 labels a deeper search could still flip: reason base or IK (the others,
    the box's shape, the hand probe and a covered box, are exact)."""
    return (direction == 0) & np.isin(reason, [REASONS.index("base"), REASONS.index("ik")])


def label_rng(scene: str, obj: str, d: int, seed: int, tag: str = "") -> np.random.Generator:
    h = hashlib.sha256(f"{scene}|{obj}|{d}|{seed}{tag}".encode()).digest()
    return np.random.default_rng(int.from_bytes(h[:8], "little"))


def to_target_frame(world, obj: str, xyyaw) -> np.ndarray:
    """World base poses (n, 3) -> poses in the frame of box obj (n, 3)."""
    x, y, _, yaw = world.box_poses[obj]
    return in_box_frame((x, y, yaw), xyyaw)


def in_box_frame(box_pose, xyyaw) -> np.ndarray:
    """World base poses (n, 3) -> poses in the frame of a box at (x, y, yaw)."""
    x, y, yaw = box_pose
    q = np.asarray(xyyaw, dtype=np.float64).reshape(-1, 3)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = q[:, 0] - x, q[:, 1] - y
    out = np.stack([c * dx + s * dy, -s * dx + c * dy, q[:, 2] - yaw], axis=1)
    out[:, 2] = (out[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return out


def tcp_in_target(world, obj: str, grasp) -> np.ndarray:
    """Tool point of a grasp in the target frame, z measured from the box's bottom face."""
    pos = np.array(grasp.pose[0], dtype=np.float64)
    pos[2] += world.sizes[obj][2] / 2
    return pos


@dataclass
class SceneLabels:
    """The labels of one scene, as arrays (one row per target / per base sample)."""

    targets: list[str]
    images: np.ndarray          # (T, 2, RES, RES) float16
    scalars: np.ndarray         # (T, N_SCALARS) float32
    reach: np.ndarray           # (T, 5, reach.N_REACH) float32
    direction: np.ndarray       # (T, 5) int8, 1 feasible
    reason: np.ndarray          # (T, 5) int8, index into REASONS
    base_target: np.ndarray     # (B,) int32 row of the target
    base_direction: np.ndarray  # (B,) int8
    base_features: np.ndarray   # (B, N_BASE_FEATURES) float32: the sample's pose and tool point
    base_candidate: np.ndarray  # (B, reach.N_CANDIDATE) float32: what the base network sees
    base_seed: np.ndarray       # (B, 3) float32
    base_label: np.ndarray      # (B,) int8
    base_sweep: np.ndarray      # (B,) bool: from the sweep (not a uniform sample)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"targets": np.array(self.targets), "images": self.images, "scalars": self.scalars,
                "reach": self.reach,
                "direction": self.direction, "reason": self.reason, "base_target": self.base_target,
                "base_direction": self.base_direction, "base_features": self.base_features,
                "base_candidate": self.base_candidate,
                "base_seed": self.base_seed, "base_label": self.base_label, "base_sweep": self.base_sweep}


def label_scene(spec, seed: int = 0, targets: list[str] | None = None, max_targets: int = 6,
                random_bases: int = RANDOM_BASES, sweep=SWEEP, dense=DENSE_SWEEP,
                dense_ik_tries: int = DENSE_IK_TRIES) -> SceneLabels:
    """Label every (target, direction) and every sampled base of a scene with the real streams."""
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    names = targets if targets is not None else [b.name for b in spec.boxes][:max_targets]
    world = World(spec)
    renderer = F.SceneRenderer(spec)
    try:
        streams = PickStreams(world)
        imgs, scal, reach, dlab, dreason = [], [], [], [], []
        bt, bd, bf, bs, bl, bsw = [], [], [], [], [], []
        covered = covered_boxes(spec)
        for ti, obj in enumerate(names):
            size = world.sizes[obj]
            bottom = world.box_poses[obj][2] - size[2] / 2
            img = renderer.height_maps(obj)
            sc = F.target_scalars(size, bottom)
            imgs.append(img.astype(np.float16))
            scal.append(sc)
            reach.append(RC.target_reach_features(spec, obj))
            row, why = [], []
            for di, d in enumerate(DIRECTIONS):
                if obj in covered:
                    row.append(0)
                    why.append(REASONS.index("covered"))
                    continue
                rng = label_rng(spec.name, obj, di, seed)
                ok, reason = _label_direction(world, streams, obj, d, rng, random_bases, sweep, img, sc,
                                              (ti, di, bt, bd, bf, bs, bl, bsw))
                if not ok and reason in ("base", "ik") and dense:
                    ok, why2 = dense_feasible(world, streams, obj, d, label_rng(spec.name, obj, di, seed, "|dense"),
                                              dense, dense_ik_tries)
                    reason = "ok" if ok else why2 if reason == "base" else reason
                row.append(int(ok))
                why.append(REASONS.index(reason))
            dlab.append(row)
            dreason.append(why)
        T = len(names)
        bf_a = np.array(bf, dtype=np.float32).reshape(-1, F.N_BASE_FEATURES)
        bt_a, bd_a = np.array(bt, dtype=np.int32), np.array(bd, dtype=np.int8)
        return SceneLabels(
            list(names), np.stack(imgs) if T else np.zeros((0, 2, F.RES, F.RES), np.float16),
            np.stack(scal) if T else np.zeros((0, F.N_SCALARS), np.float32),
            np.stack(reach) if T else np.zeros((0, 5, RC.N_REACH), np.float32),
            np.array(dlab, dtype=np.int8).reshape(T, 5), np.array(dreason, dtype=np.int8).reshape(T, 5),
            bt_a, bd_a, bf_a, RC.candidates_of_samples(bf_a, bd_a, bt_a, spec, names),
            np.array(bs, dtype=np.float32).reshape(-1, 3), np.array(bl, dtype=np.int8),
            np.array(bsw, dtype=bool))
    finally:
        renderer.close()
        world.close()


def covered_boxes(spec) -> set[str]:
    """The boxes another box stands on: not pickable until it comes off (Clear)."""
    names = {b.name for b in spec.boxes}
    return {b.on for b in spec.boxes if b.on in names}


def dense_feasible(world, streams, obj, d, rng, dense=DENSE_SWEEP, ik_tries: int = DENSE_IK_TRIES
                   ) -> tuple[bool, str]:
    """The dense sweep of a 0 label: whether any base of `dense` gives a grasp (early exit).
    Records no base samples (the base labels keep their definition: uniform + first sweep)."""
    from treetamp.streams.ring import MAX_REACH
    from treetamp.world import robot as R

    g = streams.grasp(obj, d)
    if isinstance(g, Failed):
        return False, "grasp"
    tcp = streams.grasp_matrix(obj, g)[:3, 3]
    why = "base"
    for s in dense:
        q = streams.base_from_seed(obj, g, s)
        if q is None:
            return False, "base"
        sx, sy = streams.shoulder_xy(q.as_tuple())
        if math.dist((sx, sy, R.SHOULDER_Z), tuple(tcp)) > MAX_REACH:
            continue
        res = streams.base_position(obj, g, s)
        if isinstance(res, Failed):
            continue
        why = "ik"
        for _ in range(ik_tries):
            if not isinstance(streams.inverse_kinematics(obj, g, res, rng), Failed):
                return True, "ok"
    return False, why


def search_feasible(world, streams, obj, d, rng, seeds: int = SEARCH_SEEDS,
                    ik_tries: int = SEARCH_IK_TRIES) -> tuple[bool, str]:
    """dense_feasible over `seeds` uniform seeds of rng instead of the fixed grid: it reaches
    the patches between DENSE_SWEEP's cells, and asks no model which zeros deserve it."""
    return dense_feasible(world, streams, obj, d, rng, [tuple(map(float, v)) for v in rng.random((seeds, 3))],
                          ik_tries)


def poses_feasible(world, streams, obj, d, rng, poses, ik_tries: int = DENSE_IK_TRIES) -> bool:
    """Whether IK succeeds from any of the given base poses ((k, 3) x, y, yaw in the target's
    frame, e.g. the base network's best cells of reach.ring_grid) with a free base: a witness
    search for 0 labels a model doubts. A success is a real grasp, so a label it flips is
    right whatever proposed the poses."""
    from treetamp.world.types import BaseConf

    g = streams.grasp(obj, d)
    if isinstance(g, Failed):
        return False
    x, y, _, yaw = world.box_poses[obj]
    c, s = math.cos(yaw), math.sin(yaw)
    for q in np.asarray(poses, dtype=np.float64).reshape(-1, 3):
        wq = BaseConf(x + c * q[0] - s * q[1], y + s * q[0] + c * q[1], q[2] + yaw)
        if streams.cc.base_check(wq.as_tuple()):
            continue
        for _ in range(ik_tries):
            if not isinstance(streams.inverse_kinematics(obj, g, wq, rng), Failed):
                return True
    return False


def _label_direction(world, streams, obj, d, rng, random_bases, sweep, img, sc, out) -> tuple[bool, str]:
    ti, di, bt, bd, bf, bs, bl, bsw = out
    if isinstance(streams.grasp_direction(obj, d), Failed):
        return False, "geometry"
    g = streams.grasp(obj, d)
    if isinstance(g, Failed):
        return False, "grasp"
    tcp = tcp_in_target(world, obj, g)
    found, last = False, "base"

    def attempt(s, swept: bool) -> bool:
        nonlocal last
        q = streams.base_from_seed(obj, g, s)
        res = streams.base_position(obj, g, s)
        ok = False
        if isinstance(res, Failed):
            last = "base" if last == "base" else last
        else:
            a = streams.inverse_kinematics(obj, g, res, rng)
            ok = not isinstance(a, Failed)
            if not ok:
                last = "ik"
        if q is not None:
            feats = F.base_features(img[1].astype(np.float32), sc, tcp, to_target_frame(world, obj, q.as_tuple()))
            bt.append(ti); bd.append(di); bf.append(feats[0]); bs.append(np.asarray(s, np.float32))
            bl.append(int(ok)); bsw.append(swept)
        return ok

    for _ in range(random_bases):
        found |= attempt(rng.uniform(0, 1, 3), False)
    if not found:
        for s in sweep:
            if attempt(np.array(s), True):
                found = True
                break
    return found, ("ok" if found else last)
