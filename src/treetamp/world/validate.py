"""Replay a plan in a freshly loaded scene and check it densely (DESIGN §9 `validated`).

Segments, in order: BaseTraj (the base drives with the arm as it is), ArmTraj (the
arm moves at the current base), ("attach", obj, Grasp), ("detach", obj) (the hand lets
the box go where it is: it stays there). Every edge is interpolated at
2 cm / 0.05 rad and checked for collisions (robot, held box) and joint limits; each
segment must start where the robot is; at an attach the tool point must be at the
grasp within 5 mm / 2 deg; at the end every goal fact must hold (world/goals.py:
`(Holding B)` in the hand, `(On B S)` resting inside S) and no two boxes interpenetrate.

The box about to be grasped may be touched during the arm motion that ends at its
grasp (the fingers close around it), and a box just let go during the first edge of the
next arm motion (the hand backing out of it); everything else counts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from treetamp.world.collision import CollisionChecker
from treetamp.world.goals import final_problems
from treetamp.world.motion import ARM_RES, BASE_RES, base_diff, interpolate, plain_diff
from treetamp.world.scenario import SceneSpec
from treetamp.world.sim import World, pose_matrix
from treetamp.world.types import ArmTraj, BaseConf, BaseTraj, Grasp

POS_TOL = 0.005
ROT_TOL = math.radians(2.0)
START_TOL = 1e-3


@dataclass(frozen=True)
class ValidationReport:
    ok: bool
    problems: list[str] = field(default_factory=list)
    checks: int = 0


def _next_target(segments, i: int) -> str | None:
    for seg in segments[i + 1:]:
        if isinstance(seg, tuple) and seg and seg[0] == "attach":
            return seg[1]
        if isinstance(seg, ArmTraj):
            return None
    return None


def validate_plan(spec: SceneSpec, segments, world: World | None = None) -> ValidationReport:
    """Replay in a fresh scene: a new World, or `world` (never the one that planned)
    reloaded with the scene, as a planning session does to skip the robot's load."""
    if world is not None:
        world.reload(spec)
        return _replay(world, spec, list(segments))
    world = World(spec)
    try:
        return _replay(world, spec, list(segments))
    finally:
        world.close()


def _replay(world: World, spec: SceneSpec, segments) -> ValidationReport:
    cc = CollisionChecker(world, margin=0.0)        # real contact only: planning kept a margin
    problems: list[str] = []
    lo, hi = np.array(world.model.lower), np.array(world.model.upper)
    released: str | None = None
    for i, seg in enumerate(segments):
        where = f"segment {i}"
        if isinstance(seg, BaseTraj):
            pts = [np.array(c.as_tuple()) for c in seg.waypoints]
            if not pts:
                problems.append(f"{where}: empty base path")
                continue
            cur = np.array(world.base)
            if np.max(np.abs(base_diff(cur, pts[0]))) > START_TOL:
                problems.append(f"{where}: base path starts at {seg.waypoints[0]}, robot is at "
                                f"{BaseConf(*world.base)}")
            for a, b in zip(pts, pts[1:]):
                for q in [a] + interpolate(a, b, base_diff, BASE_RES):
                    hit = cc.check(tuple(q), world.arm, self_check=False)
                    if hit:
                        problems.append(f"{where}: base at ({q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}) hits {hit}")
                        break
                else:
                    continue
                break
            world.apply_base(seg.waypoints[-1])
        elif isinstance(seg, ArmTraj):
            pts = [np.array(c, dtype=float) for c in seg.path]
            if not pts or any(len(c) != 7 for c in pts):
                problems.append(f"{where}: arm path must be a list of 7-joint configurations")
                continue
            if np.max(np.abs(pts[0] - np.array(world.arm))) > START_TOL:
                problems.append(f"{where}: arm path does not start at the current arm configuration")
            ignore = tuple(t for t in (_next_target(segments, i),) if t)
            bad = False
            for e, (a, b) in enumerate(zip(pts, pts[1:])):
                edge_ignore = ignore + ((released,) if released and e == 0 else ())
                for q in [a] + interpolate(a, b, plain_diff, ARM_RES):
                    if np.any(q < lo - 1e-6) or np.any(q > hi + 1e-6):
                        problems.append(f"{where}: joint limits violated at {np.round(q, 3).tolist()}")
                        bad = True
                        break
                    hit = cc.check(world.base, tuple(q), ignore=edge_ignore)
                    if hit:
                        problems.append(f"{where}: arm hits {hit} at {np.round(q, 3).tolist()}")
                        bad = True
                        break
                if bad:
                    break
            world.apply_arm(tuple(float(v) for v in pts[-1]))
            released = None
        elif isinstance(seg, tuple) and len(seg) == 3 and seg[0] == "attach":
            _, obj, grasp = seg
            if not isinstance(grasp, Grasp) or world.kinds.get(obj) != "box":
                problems.append(f"{where}: attach needs a box name and a Grasp, got {obj!r}")
                continue
            if world.held is not None:
                problems.append(f"{where}: attach {obj} while holding {world.held[0]}")
            world.sync()
            reached = world.tcp_pose_sim()
            want = world.object_matrix(obj) @ pose_matrix(*grasp.pose)
            pos = float(np.linalg.norm(reached[:3, 3] - want[:3, 3]))
            cos = (np.trace(reached[:3, :3].T @ want[:3, :3]) - 1) / 2
            rot = math.acos(max(-1.0, min(1.0, cos)))
            if pos > POS_TOL or rot > ROT_TOL:
                problems.append(f"{where}: grasp of {obj} missed by {pos * 1000:.1f} mm, "
                                f"{math.degrees(rot):.1f} deg")
            world.attach(obj, grasp)
        elif isinstance(seg, tuple) and len(seg) == 2 and seg[0] == "detach":
            if world.held is None or world.held[0] != seg[1]:
                problems.append(f"{where}: detach {seg[1]} while holding "
                                f"{world.held[0] if world.held else 'nothing'}")
                continue
            world.detach(seg[1])
            released = seg[1]
        else:
            problems.append(f"{where}: unknown segment {type(seg).__name__}")
    problems += final_problems(spec, world)
    return ValidationReport(not problems, problems, world.counters.collision_checks)
