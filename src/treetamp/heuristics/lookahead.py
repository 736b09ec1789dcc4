"""The grasp a box is picked with is the grasp it is set down with: the odds of each grasp
direction at the placements a plan has in store for the box.

A branch picks a box with one grasp and carries it to every placement its plan gives it
(set aside, then put back; into a tray) without choosing again. A side grasp that lifts the
box off its table may find no arm pose at a tray among boxes set down before it, where a top
grasp would: sorting20-0-009 under one model spent 24 IK failures setting boxes down with
side grasps, none picking them up. The direction network can say so before the pick: set
down there with grasp d is, for the arm, picking the box up from there with grasp d (the
same argument as a placement's base ranking, policy.score_bases), so it is asked about the
box standing at the spot the placement ranking would give it, in the scene as it stands.
"""
from __future__ import annotations

import zlib
from typing import Sequence

import numpy as np

from treetamp.engine.kinds import Failed
from treetamp.heuristics.placement_room import HAND_CHECKS, base_room, hand_hits
from treetamp.heuristics.scene_now import placement_scores
from treetamp.world.placing import placements_from_seeds
from treetamp.world.types import DIRECTIONS, Placement

DIRECTION_STREAM = "sample-grasp-direction"      # data/pick_stream.pddl's decision streams
PLACE_STREAM = "sample-place-pose"
# Probabilities above SURE rank as equals, so the given order (the top grasp first) decides
# between them: the networks are right on ~98.5 % of held-out directions, so 0.9999 against
# 1.0000 is no information, and it was deciding sorting boxes' grasps (version 12 made a
# side grasp the favourite of 17 of 120 sorting-20 boxes that way, version 8 of 7; a side
# grasp fails at a tray in 7 of 39 placements, a top grasp in 0 of 170).
SURE = 0.99


def _sure(p: float) -> float:
    return min(p, SURE)


def later_surfaces(steps: Sequence, obj: str, surfaces: set[str]) -> list[str]:
    """The surfaces the branch's later steps set `obj` down on with the grasp chosen now
    (its sample-place-pose steps before the box's next direction choice), in order; only
    named tables and regions (a surface the skeleton leaves open is not known yet)."""
    out = []
    for s in steps:
        stream, inputs = getattr(s, "stream", ""), getattr(s, "inputs", ())
        if not inputs or str(inputs[0]) != obj:
            continue
        if stream == DIRECTION_STREAM:
            break
        if stream == PLACE_STREAM and len(inputs) > 1 and str(inputs[1]) in surfaces:
            out.append(str(inputs[1]))
    return out


def rank_directions(picks: Sequence[tuple[float, object]], odds: dict[str, float], threshold: float
                    ) -> list[tuple[float, object]]:
    """(pick probability, direction) best first: those at or above `threshold` by the pick's
    probability times their placing odds (1 where `odds` has none), then the rest by the
    pick's alone; ties (and probabilities above SURE, which rank as SURE) keep the given
    order. Only directions the pick is likely to take are weighed by their later placements:
    below the threshold the pick's own odds are the news (clutter18-0-002 turned to a 0.01
    side grasp over a 0.02 top grasp that would not fit its spot, and 441 bases hit the
    table)."""
    def key(k: int):
        p, d = picks[k]
        likely = p >= threshold
        p = _sure(p)
        return (not likely, -p * (_sure(odds.get(str(d), 1.0)) if likely else 1.0), -p, k)
    return [picks[k] for k in sorted(range(len(picks)), key=key)]


def worth_looking(picks: Sequence[tuple[float, object]], threshold: float) -> bool:
    """Whether the odds could change rank_directions' first choice: two or more likely picks,
    the pick's favourite not the top grasp. A top grasp sets a box down almost always (3
    failures in 311 placements of 10 sorting-20 searches, against 91 in 246 for side grasps;
    benchmarks/placement_views.py), and no direction's product beats the favourite's pick
    probability at odds 1; the look ahead costs a view (~9 ms, a tenth of a one-box placement)."""
    likely = [(p, k) for k, (p, _) in enumerate(picks) if p >= threshold]
    if len(likely) < 2:
        return False
    best = min(likely, key=lambda t: (-_sure(t[0]), t[1]))[1]
    return str(picks[best][1]) != str(DIRECTIONS[0])


def spots(world, streams, floor, spec, obj: str, surface: str, grasps: dict, seeds: np.ndarray
          ) -> dict:
    """{direction: (Placement, room)} for each grasp of `grasps`: the placement of `obj` on
    `surface` the policy's placement ranking would try first with it (room_first's order:
    the first of the best HAND_CHECKS seeds with room for the hand and, set aside on a
    table, for a base; else the best seed, room False). Empty when no seed places it."""
    score = placement_scores(spec, obj, world.sizes[obj], surface, seeds)
    order = [int(i) for i in np.argsort(-score, kind="stable") if score[i] > 0]
    got = placements_from_seeds(spec, obj, surface, seeds[order[:HAND_CHECKS]])
    places = [Placement(obj, surface, *g) for g in got if g is not None]
    if not places:
        return {}
    aside = any(t.name == surface for t in spec.tables)
    out = {}
    for d, grasp in grasps.items():
        out[d] = (places[0], False)
        for place in places:
            if not hand_hits(streams, obj, grasp, place) and (not aside or base_room(streams, floor, obj, grasp, place)):
                out[d] = (place, True)
                break
    return out


def placing_odds(policy, obj: str, surfaces: Sequence[str]) -> np.ndarray:
    """(5,) per direction of DIRECTIONS: the product, over the later placements, of the
    direction network's probability for that direction with the box standing at its spot
    (0 where no spot of the first HAND_CHECKS has room for its hand). A direction whose
    grasp the hand probe rules out where the box stands now gets 1 (the pick's own score
    is 0).

    The candidate spots come from a generator of their own, seeded by box and surface: a
    look ahead that changes no choice leaves the search's draws as they were."""
    world, streams = policy.world, policy.streams
    _, spec = policy.scene()
    grasps = {d: g for d, g in zip(DIRECTIONS, policy.grasps(obj)) if not isinstance(g, Failed)}
    odds = np.ones(len(DIRECTIONS))
    for surface in surfaces:
        seeds = np.random.default_rng(zlib.crc32(f"{obj}|{surface}".encode())).random((policy.candidates, 3))
        at = spots(world, streams, policy.floor, spec, obj, surface, grasps, seeds)
        probs: dict[Placement, np.ndarray] = {}
        for d, (place, room) in at.items():
            di = DIRECTIONS.index(d)
            if not room:
                odds[di] = 0.0
                continue
            if place not in probs:
                # the hand probe of the view, at the spot: each grasp's open hand there
                hand = [e in grasps and (at[e] == (place, True) or not hand_hits(streams, obj, grasps[e], place))
                        for e in DIRECTIONS]
                probs[place] = policy.view(obj, place, hand)[2]
            odds[di] *= probs[place][di]
    return odds
