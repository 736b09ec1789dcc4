"""Whether a placement leaves room for the robot that sets the box down there: for the hand
that holds the box, and (set aside on a table) for a base. The learned policy moves the seeds
without room after the rest of its placement ranking (never drops them: it never prunes the
last option). Geometry only: the free-floating hand of the streams' collision checker, and the
base footprint against the floor's rectangles in exact 2-D."""
from __future__ import annotations

from typing import Sequence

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
               ) -> Sequence[np.ndarray]:
    """The seeds in `order`, those of the best HAND_CHECKS positive ones without room moved
    after every other positive one (zero scores stay last).

    The hand's pose at a placement is fixed by the grasp, whatever the base: if the open hand
    there (or LIFT above, where it comes from) hits a box already set down, every base's IK
    collides (sorting10-0-000: 51 of 56 failures were such IK collisions, most with boxes
    placed earlier in the strip; 36 s -> 3.3 s). A spot set aside on a table also needs a base
    in its reach ring (`base_room`, ~1.5 ms, so not asked of goal regions).

    The room of a seed is looked at when the walk down the ranking reaches it (`RoomFirst`):
    most placements take the first spot, and checking all 24 was ~5 ms a ranking."""
    held = world.held
    if held is None or held[0] != obj:
        return [seeds[i] for i in order]
    aside = any(t.name == surface for t in world.spec.tables)
    return RoomFirst(lambda i: _no_room(world, streams, floor, obj, surface, seeds[i], held[1], aside),
                     seeds, list(order), score)


def _no_room(world, streams, floor, obj: str, surface: str, seed, grasp, aside: bool) -> bool:
    got = placement_from_seed(world.spec, obj, surface, seed)
    if got is None:
        return False
    place = Placement(obj, surface, *got)
    return hand_hits(streams, obj, grasp, place) or (aside and not base_room(streams, floor, obj, grasp, place))


class RoomFirst(Sequence):
    """room_first's order as a sequence that checks a seed's room only when an index past
    it is read. The order it gives is the eager one: the positive seeds with room (every one
    past the first HAND_CHECKS counts as such), then the checked ones without, then the
    rest. Its rankings are keyed by the scene as it stands (policy._next_placement), and a
    node asks with the world at its own state, so a later check sees what an early one did."""

    def __init__(self, no_room, seeds: np.ndarray, order: list, score) -> None:
        self._no_room, self._seeds = no_room, seeds
        self._positive = [i for i in order if score[i] > 0]
        self._rest = [i for i in order if score[i] <= 0]
        self._checks = min(HAND_CHECKS, len(self._positive))
        self._first: list[int] = []
        self._hits: list[int] = []
        self._looked = 0                  # positives looked at so far

    def __len__(self) -> int:
        return len(self._positive) + len(self._rest)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(k)
        while len(self._first) <= k and self._looked < len(self._positive):
            i = self._positive[self._looked]
            self._looked += 1
            (self._hits if self._looked <= self._checks and self._no_room(i) else self._first).append(i)
        if k < len(self._first):
            return self._seeds[self._first[k]]
        k -= len(self._first)
        return self._seeds[self._hits[k] if k < len(self._hits) else self._rest[k - len(self._hits)]]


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
