"""The physics check of the standard problem types (world/generate_standard.py): what makes
a generated scene an instance of its type, asked of the robot's own deterministic probes,
the hand probe (PickStreams.grasp: what it hits closes that side for every base) and
`feasible` (a free hand, a base in the reach ring that hits nothing, and IK from it)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from treetamp.world.generate_rearrange import PACK_GAP
from treetamp.world.goals import parse_goal
from treetamp.world.scenario import SceneSpec

# Base seeds (radius, angle, yaw in the reach ring) a probe tries per direction: facing the
# target first, angles spread early; IK (the expensive part) from IK_BASES free ones at most.
SEEDS = tuple((r, a, y) for y in (0.5, 0.3, 0.7) for r in (0.5, 0.2, 0.8)
              for a in (0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.8, 0.4, 0.6))
IK_BASES = 6


def blockers_of(spec: SceneSpec) -> dict[str, tuple[str, ...]]:
    """Each goal target's blockers, by the families' naming (none for sorting, distractors)."""
    targets = [f[1] for f in parse_goal(spec.goal) if f[0] == "on"]
    num = {t: int(t[3:]) for t in targets}
    if spec.family == "clutter":
        return {t: (f"box{num[t] + 1}", f"box{num[t] + 2}") for t in targets}
    if spec.family == "nonmonotonic":
        return {t: (f"box{num[t] + 1}",) for t in targets}
    return {t: () for t in targets}


def region_layout(spec: SceneSpec, region: str) -> list[tuple[str, float, float]] | None:
    """A witness that the boxes the goal puts On `region` fit into it at once: a grid of
    cells as wide as the widest box (any quarter turn fits), PACK_GAP apart; None if none fits."""
    names = [f[1] for f in parse_goal(spec.goal) if f[0] == "on" and f[2] == region]
    g = next(r for r in spec.regions if r.name == region)
    w = max(max(spec.box(k).size[:2]) for k in names)
    margin = 0.003
    for rows in range(1, len(names) + 1):
        cols = math.ceil(len(names) / rows)
        if all(c * w + (c - 1) * PACK_GAP + 2 * margin <= span
               for c, span in ((cols, g.size[0]), (rows, g.size[1]))):
            x0 = g.center[0] - g.size[0] / 2 + margin + w / 2
            y0 = g.center[1] - g.size[1] / 2 + margin + w / 2
            return [(k, x0 + (i % cols) * (w + PACK_GAP), y0 + (i // cols) * (w + PACK_GAP))
                    for i, k in enumerate(names)]
    return None


def closed_by(ps, spec: SceneSpec, obj: str, movable) -> list[str]:
    """Why some direction of obj is not closed by its shape or by a box in `movable` (empty:
    every direction is). The hand probe is deterministic: what it hits closes that side for
    every base."""
    from treetamp.streams import grasps as G
    from treetamp.world.types import DIRECTIONS, Direction

    out = []
    for d in DIRECTIONS:
        if G.infeasible_reason(Direction(str(d)), spec.box(obj).size):
            continue
        g = ps.grasp(obj, d)
        culprits = getattr(g, "culprits", None)
        if culprits is None:
            out.append(f"{obj} {d} is open")
        elif not culprits or culprits[0] not in movable:
            out.append(f"{obj} {d}: {g.detail}, not one of {', '.join(movable)}")
    return out


def feasible(ps, obj: str) -> bool:
    """Whether some direction of obj has a free hand, a collision-free base within reach and
    an IK solution from it (deterministic). Base seeds that put the base into something are
    skipped before IK (the expensive part): SEEDS of them, at most IK_BASES tried by IK."""
    from treetamp.engine.kinds import Failed
    from treetamp.world.types import DIRECTIONS

    rng = np.random.default_rng(0)
    for d in DIRECTIONS:
        if isinstance(ps.grasp_direction(obj, d), Failed):
            continue
        g = ps.grasp(obj, d)
        if isinstance(g, Failed):
            continue
        tried = 0
        for s in SEEDS:
            q = ps.base_position(obj, g, s)
            if isinstance(q, Failed):
                continue
            if not isinstance(ps.inverse_kinematics(obj, g, q, rng), Failed):
                return True
            tried += 1
            if tried == IK_BASES:
                break
    return False


def physics_problems(spec: SceneSpec) -> list[str]:
    """What makes the scene not an instance of its type (empty when it is one): a region too
    small for its boxes; a target of sorting or distractors that cannot be grasped; a target
    of clutter or nonmonotonic with a direction not closed by one of its blockers (or its
    shape), or none of whose blockers can be grasped and, once gone, leaves it graspable."""
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    out = []
    for region in sorted({f[2] for f in parse_goal(spec.goal) if f[0] == "on"}):
        if region_layout(spec, region) is None:
            out.append(f"{region} cannot hold its boxes")
    units = blockers_of(spec)
    movable: dict[str, list[str]] = {}
    with World(spec) as w:
        ps = PickStreams(w)
        for target, blockers in units.items():
            if not blockers:
                if not feasible(ps, target):
                    out.append(f"{target} cannot be grasped")
                continue
            out += closed_by(ps, spec, target, blockers)
            # the beside one first: without it the outward face is free (clutter)
            movable[target] = [k for k in reversed(blockers) if feasible(ps, k)]
            if not movable[target]:
                out.append(f"no blocker of {target} can be grasped")
            if out:
                return out
    for target, ks in movable.items():
        for k in ks:
            with World(replace(spec, boxes=tuple(x for x in spec.boxes if x.name != k))) as w:
                if feasible(PickStreams(w), target):
                    break
        else:
            out.append(f"{target} cannot be grasped with any one of {', '.join(ks)} gone")
    return out
