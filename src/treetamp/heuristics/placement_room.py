"""Whether a placement leaves room for the robot that sets the box down there: for the hand
that holds the box, and (set aside on a table) for a base. The learned policy moves the seeds
without room after the rest of its placement ranking (never drops them: it never prunes the
last option). Geometry only: the free-floating hand of the streams' collision checker, and the
base footprint against the floor's rectangles in exact 2-D."""
from __future__ import annotations

import numpy as np

from treetamp.heuristics.reach import overlaps
from treetamp.streams import ring as RG
from treetamp.streams.pick import LIFT
from treetamp.world.placing import placement_from_seed
from treetamp.world.types import Placement

HAND_CHECKS = 24                 # placements, best first, checked for room
BASE_PROBES = 32                 # ring seeds tried per placement for a base clear of the tables
_BASE_PROBE_SEEDS = np.random.default_rng(0).random((BASE_PROBES, 3))


def ring_poses(streams, obj: str, grasp, seeds: np.ndarray, place=None) -> np.ndarray | None:
    """streams.base_from_seed for many seeds at once: (n, 3) world (x, y, yaw), or None."""
    ring = streams.ring(obj, grasp, place)
    if ring is None:
        return None
    s = np.clip(seeds, 0.0, 1.0)
    tcp = streams.grasp_matrix(obj, grasp, place)
    return np.stack(RG.base_from_seed(tcp[0, 3], tcp[1, 3], ring, s[:, 0], s[:, 1], s[:, 2], np), axis=1)


def room_first(world, streams, floor, obj: str, surface: str, seeds: np.ndarray, order, score
               ) -> list[np.ndarray]:
    """The seeds in `order`, those of the best HAND_CHECKS positive ones without room moved
    after every other positive one (zero scores stay last).

    The hand's pose at a placement is fixed by the grasp, whatever the base: if the open hand
    there (or LIFT above, where it comes from) hits a box already set down, every base's IK
    collides (sorting10-0-000: 51 of 56 failures were such IK collisions, most with boxes
    placed earlier in the strip; 36 s -> 3.3 s). A spot set aside on a table also needs a base
    in its reach ring (`base_room`, ~1.5 ms, so not asked of goal regions)."""
    held = world.held
    if held is None or held[0] != obj:
        return [seeds[i] for i in order]
    grasp = held[1]
    positive = [i for i in order if score[i] > 0]
    checked = positive[:HAND_CHECKS]
    aside = any(t.name == surface for t in world.spec.tables)
    hits = set()
    for i in checked:
        got = placement_from_seed(world.spec, obj, surface, seeds[i])
        if got is None:
            continue
        place = Placement(obj, surface, *got)
        if hand_hits(streams, obj, grasp, place) or (aside and not base_room(streams, floor, obj, grasp, place)):
            hits.add(i)
    first = [i for i in positive if i not in hits]
    return [seeds[i] for i in first + [i for i in checked if i in hits] + [i for i in order if score[i] <= 0]]


def hand_hits(streams, obj: str, grasp, place: Placement) -> bool:
    """Whether the open hand at the placement's grasp, or LIFT above it, hits a body."""
    tcp = streams.grasp_matrix(obj, grasp, place)
    lifted = tcp.copy()
    lifted[2, 3] += LIFT
    cc = streams.cc
    return bool(cc.gripper_check(tcp, ignore=(obj,)) or cc.gripper_check(lifted, ignore=(obj,)))


def base_room(streams, floor, obj: str, grasp, place: Placement) -> bool:
    """Whether some base of the reach ring round the placement stands clear of the tables and
    obstacles (BASE_PROBES fixed ring seeds). A spot set aside deep in a table, or at an edge
    facing another table, has none: nonmonotonic4-0-012 tried 131 bases for 5 such spots,
    120 of them in a table."""
    poses = ring_poses(streams, obj, grasp, _BASE_PROBE_SEEDS, place)
    return poses is not None and not bool(overlaps(poses, floor).all())
