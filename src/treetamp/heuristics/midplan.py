"""Scenes as a plan leaves them halfway: the datagen family `placed`.

The generated families show boxes where a generator stood them: apart, near table edges.
The search asks the networks about other scenes too: a box set down in a tray among boxes
set down before it (the placement's base ranking, policy.score_bases; the odds of a grasp
at a later placement, lookahead.py), or blockers set aside on a table. A model trained on
the generated scenes alone (version 7, MODEL_CARD) scored such scenes worse than an older
one: accuracy 0.962 against 0.977, AUROC 0.988 against 0.995, on the 557 placements of 10
sorting-20 searches (benchmarks/placement_views.py; the outcome: IK from one of the 8 best
bases). So this family takes a scene of a type that sets boxes down (sorting, packing,
kitchen, distractors, nonmonotonic, clutter, at sizes up to the benchmark's) and carries
out part of its plan the way the learned policy would: the boxes of some goal facts set down at the best spot of
scene_now.placement_scores (hugging a region's border and the boxes there), some blockers
set aside on a table. The boxes moved come first in the scene (the labeller's targets are
its first boxes), the last one set down first.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from treetamp.heuristics.scene_now import placement_scores
from treetamp.world.goals import parse_goal, surface_rect
from treetamp.world.placing import placement_from_seed

SOURCES = ("sorting", "packing", "kitchen", "distractors", "nonmonotonic", "clutter")
SIZES = {"sorting": (6, 20), "kitchen": (2, 4), "distractors": (10, 50), "nonmonotonic": (2, 4),
         "clutter": (9, 18)}
CANDIDATES = 128          # placement seeds per move, as the policy ranks (policy.DEFAULT_CANDIDATES)
MAX_ASIDE = 3             # blockers set aside at most


def source_scene(family: str, rng: np.random.Generator):
    """One generated scene of `family` at a size drawn from SIZES (packing: its own draw)."""
    from treetamp.world.generate_kitchen import kitchen_scenes
    from treetamp.world.generate_rearrange import packing_scenes
    from treetamp.world.generate_standard import SIZES as STEPS, standard_scenes

    seed = int(rng.integers(2 ** 31))
    if family == "packing":
        return packing_scenes(1, seed)[0]
    lo, hi = SIZES[family]
    if family == "kitchen":
        return kitchen_scenes(1, seed, int(rng.integers(lo, hi + 1)))[0]
    step = STEPS[family][2]
    size = lo + step * int(rng.integers((hi - lo) // step + 1))
    return standard_scenes(family, 1, seed, size)[0]


def moves_of(spec) -> tuple[list[tuple[str, str]], list[str]]:
    """(box, surface) of the goal's placements (On facts on a table or region; a kitchen
    box's sink or stove for its Cleaned or Cooked), and the boxes no goal moves."""
    regions = {r.name: r for r in spec.regions}
    surfaces = set(regions) | {t.name for t in spec.tables}
    kind = {"cleaned": "sink", "cooked": "stove"}
    moves, named = [], set()
    for fact in parse_goal(spec.goal):
        head, args = fact[0], fact[1:]
        if head == "on" and len(args) == 2 and args[1] in surfaces:
            moves.append((args[0], args[1]))
        elif head in kind and args:
            moves += [(args[0], r.name) for r in spec.regions if r.kind == kind[head]][:1]
        named.update(args)
    return moves, [b.name for b in spec.boxes if b.name not in named]


def set_down(spec, box: str, surface: str, rng: np.random.Generator):
    """The spec with `box` at the best of CANDIDATES placement seeds on `surface`, or None
    when no seed has room."""
    b = spec.box(box)
    seeds = rng.random((CANDIDATES, 3))
    score = placement_scores(spec, box, b.size, surface, seeds)
    best = int(np.argmax(score))
    if score[best] <= 0:
        return None
    x, y, _, yaw = placement_from_seed(spec, box, surface, seeds[best])
    table = surface_rect(spec, surface)[0]
    moved = replace(b, on=table, pose=(x, y, yaw))
    return replace(spec, boxes=tuple(moved if o.name == box else o for o in spec.boxes))


def midplan_scene(seed: int, index: int):
    """The index-th scene of the family: its source by index (SOURCES in turn), everything
    else from default_rng([seed, index]) (prefix-stable in the count)."""
    rng = np.random.default_rng([seed, index])
    spec = source_scene(SOURCES[index % len(SOURCES)], rng)
    moves, free = moves_of(spec)
    done: list[str] = []
    picked = rng.permutation(len(moves))[:1 + int(rng.integers(len(moves)))] if moves else []
    for k in picked:
        box, surface = moves[int(k)]
        if box in done:
            continue
        got = set_down(spec, box, surface, rng)
        if got is not None:
            spec, done = got, done + [box]
    if spec.family in ("nonmonotonic", "clutter") and free:
        tables = [t.name for t in spec.tables]
        for k in rng.permutation(len(free))[:int(rng.integers(MAX_ASIDE + 1))]:
            got = set_down(spec, free[int(k)], tables[int(rng.integers(len(tables)))], rng)
            if got is not None:
                spec, done = got, done + [free[int(k)]]
    first = {n: i for i, n in enumerate(reversed(done))}
    boxes = sorted(spec.boxes, key=lambda o: first.get(o.name, len(first)))
    return replace(spec, name=f"placed-{seed}-{index:03d}", family="placed", boxes=tuple(boxes))


def midplan_scenes(count: int, seed: int) -> list:
    return [midplan_scene(seed, i) for i in range(count)]
