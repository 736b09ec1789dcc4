"""`LearnedPolicy`: the decision policy of DESIGN §7, on the trained networks (NumPy only).

It ranks the decisions of the streams it was trained for, by stream name (DIRECTION_STREAM,
BASE_STREAM, PLACE_STREAM); any other decision gets the random policy's rule.

- Grasp direction (discrete): the untried direction with the highest predicted feasibility.
  Declines (returns None) when every untried direction is below `threshold` and at least one
  was tried; the search then defers the node and later asks `fallback`, which returns the best
  untried direction whatever its score. So the last option is never pruned: a wrong network
  slows the search, it cannot make it incomplete.
- Base position (continuous): `candidates` uniform seeds from the search's generator, scored
  in one batch by the base network, proposed best first (greedily spread out so that
  consecutive proposals are not near-copies). A base the robot cannot drive to in a straight
  line (its footprint swept along the segment, in exact 2-D geometry) has its score
  multiplied by DETOUR_DISCOUNT. The discount was set when a detour meant RRT-Connect
  (0.2-0.7 s); with the planar base paths a detour costs a few ms more, yet removing it made
  cluttered solves slower (docs/ARCHITECTURE.md, heuristics), so it stays. A placement's base
  is scored on the scene with the held box standing at its placement. The ranked list is
  cached per (scene as it stands, target, grasp).
- Placement seed (continuous): ranked by geometry, not a network (scene_now.placement_scores),
  the seeds without room for the hand or, set aside, for a base moved last (placement_room.py).

The view of a target is computed per scene as it stands at the node (`scene`: the boxes
where the branch has put them; nothing moved is the scene file itself, so a session's memo
of views by scene applies) and cached with its predictions: the two height maps, the reach
and approach features, the base network's summary of each direction's ring grid, and the
hand probes. The maps come from a SceneRenderer that outlives the policy (the caller's
`renderer`, else one per process, features.shared_renderer): a new pybullet client per
problem was a third of the first decision's cost; a reload is ~0.3 ms. The reach features
and the ring grid come from oneview.view_geometry, equal to the reference functions of
reach.py in one pass.
"""
from __future__ import annotations

import functools
import math
from typing import Any, Mapping, Sequence

import numpy as np

from treetamp.engine.kinds import Failed
from treetamp.heuristics import features as F
from treetamp.heuristics.labels import covered_boxes, in_box_frame, tcp_in_target
from treetamp.heuristics.lookahead import (DIRECTION_STREAM, PLACE_STREAM, later_surfaces, placing_odds,
                                           rank_directions, worth_looking)
from treetamp.heuristics.scene_now import placement_scores, scene_now
from treetamp.heuristics.nn import Models, base_inputs
from treetamp.heuristics.oneview import view_geometry
from treetamp.heuristics.placement_room import ring_poses, room_first
from treetamp.heuristics.rankings import Rankings
from treetamp.heuristics.reach import candidate_features, floor_rects, grasp_yaw, overlaps_near, surroundings
from treetamp.search.policies import RandomPolicy
from treetamp.world.types import DIRECTIONS

DEFAULT_THRESHOLD = 0.2
# The decisions the networks were trained for, by stream name (data/pick_stream.pddl);
# DIRECTION_STREAM and PLACE_STREAM come from lookahead.py, which reads plans by them too.
BASE_STREAM = "sample-base-position"
_RANDOM = RandomPolicy()
DEFAULT_CANDIDATES = 128
MIN_SEED_SPREAD = 0.12           # seeds closer than this (max norm) to a better one wait
DETOUR_DISCOUNT = 0.5            # score factor for a base not reachable in a straight line
DRIVE_STEP = 0.05                # m (and 0.1 rad) between swept footprints of a straight drive


@functools.lru_cache(maxsize=4)
def default_models(folder: str | None = None) -> Models:
    return Models.load(folder)


class LearnedPolicy:
    name = "learned"
    reads_world = True          # the search puts the world at the node before asking

    def __init__(self, world, streams, models: Models | None = None, threshold: float = DEFAULT_THRESHOLD,
                 candidates: int = DEFAULT_CANDIDATES, renderer: F.SceneRenderer | None = None,
                 views: dict | None = None) -> None:
        """`renderer`: a SceneRenderer to draw the maps with (a planning session's, reused
        across its problems; the policy switches it to this world's scene when it first
        needs it and never closes it); None uses the process's shared one.

        `views`: a planning session's memo of views by (scene, box, models). A view is a
        function of the scene as its file states it (the pick skeletons look at a target
        before anything moved), so a scene solved again, as the bench's repeats and a
        replanning program do, reuses it exactly; None keeps views for this solve only."""
        self.world, self.streams = world, streams
        self.models = models if models is not None else default_models()
        self.threshold, self.candidates = threshold, candidates
        self._renderer = renderer
        self._memo = views
        self._views: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ranked: dict[tuple, list[np.ndarray]] = {}
        self.rankings = Rankings()        # the decision nodes' walks down the shared rankings
        self._env: dict[tuple, Any] = {}
        self._reach: dict[tuple, np.ndarray] = {}
        self._scenes: dict[tuple, Any] = {}
        self._floor: np.ndarray | None = None     # the floor-standing rectangles, for straight_free
        self._later: tuple = ()                    # the branch's steps after the one asked about
        self._odds: dict[tuple, np.ndarray] = {}
        self._grasps: dict[tuple, tuple] = {}
        spec = world.spec
        self._surfaces = {t.name for t in spec.tables} | {r.name for r in spec.regions}

    # ------------------------------------------------------------ the view of a target
    def scene(self, place=None):
        """(key, SceneSpec) of the boxes where they stand now, at the node the search is at;
        with `place` (a Placement of the held box), that box standing there. Nothing moved
        and nothing held: the scene's own spec, so a session's memo of views still applies."""
        w = self.world
        held = w.held[0] if w.held is not None else None
        key = (tuple(w.box_poses.values()), held, place)
        got = self._scenes.get(key)
        if got is None:
            spec = scene_now(w, place)
            got = self._scenes[key] = (key if spec is not w.spec else (), spec)
        return got

    def view(self, obj: str, place=None, hand=None):
        """(images, scalars, direction probabilities (5,), embedding, reach features) of a box
        in the scene as it stands now, cached. With `place`, the box standing there, and
        `hand` (5 bools) what the hand probe would say there (the probe of the streams runs
        where the box stands)."""
        skey, spec = self.scene(place)
        v = self._views.get((skey, obj))
        if v is not None:
            return v
        key = (spec, obj, id(self.models))   # hashing a spec: only on a miss here
        if self._memo is not None:
            v = self._views[(skey, obj)] = self._memo.get(key)
        if v is None:
            renderer = self._renderer if self._renderer is not None else F.shared_renderer()
            renderer.show(spec)
            size = self.world.sizes[obj]
            bottom = spec.bottom(spec.box(obj))
            img = renderer.height_maps(obj)
            sc = F.target_scalars(size, bottom)
            reach, grid = view_geometry(spec, obj, self._surroundings(skey, spec, obj), full=False)
            self._reach.setdefault((skey, obj), reach)
            summary = self.models.summary(grid[None], reach[None])
            # The hand probe (sample-grasp) is deterministic and cheap, and the search runs it
            # next anyway: directions it rules out are certain failures, not predictions.
            # A box with another on it is not the network's either: the planner picks only
            # clear boxes (labels.covered_boxes; its labels are all 0, reason "covered").
            if hand is None:
                hand = [obj not in covered_boxes(spec) and not isinstance(g, Failed) for g in self.grasps(obj)]
            probs, emb = self.models.direction_probs(img[None], sc[None], reach[None], summary, np.array([hand]))
            v = self._views[(skey, obj)] = (img, sc, probs[0], emb[0], reach)
            if self._memo is not None:
                self._memo[key] = v
        return v

    def grasps(self, obj: str) -> tuple:
        """sample-grasp's answer (a Grasp or Failed) per direction for a box where it stands
        now, cached: the view's hand mask and the look ahead's grasps."""
        skey, _ = self.scene()
        got = self._grasps.get((skey, obj))
        if got is None:
            got = self._grasps[(skey, obj)] = tuple(self.streams.grasp(obj, d) for d in DIRECTIONS)
        return got

    def direction_scores(self, obj: str) -> dict[str, float]:
        return {str(d): float(p) for d, p in zip(DIRECTIONS, self.view(obj)[2])}

    def close(self) -> None:
        """Nothing to free: the renderer is the caller's or the process's (kept for callers
        that close policies)."""

    def _surroundings(self, skey, spec, obj: str):
        env = self._env.get((skey, obj))
        if env is None:
            env = self._env[(skey, obj)] = surroundings(spec, obj)
        return env

    def reach(self, skey, spec, obj: str) -> np.ndarray:
        """The reach features of a box in a scene (view_geometry's, without rendering)."""
        r = self._reach.get((skey, obj))
        if r is None:
            r = self._reach[(skey, obj)] = view_geometry(spec, obj, self._surroundings(skey, spec, obj),
                                                          full=False, with_grid=False)[0]
        return r

    # ------------------------------------------------------------ the Policy protocol
    def look_ahead(self, steps) -> None:
        self._later = steps

    def propose(self, step, decision, bindings: Mapping[str, Any], tried: Sequence[Any],
                rng: np.random.Generator) -> Any:
        # Keyed on the stream, not the decision's shape: a task's own decisions get the
        # random policy's rule, the networks only the decisions they were trained for.
        stream = getattr(step, "stream", "")
        if stream == DIRECTION_STREAM and decision.kind == "discrete":
            ranked = self._rank_directions(step, decision, tried)
            if not ranked:
                return None
            if max(p for p, _ in ranked) < self.threshold and len(tried) > 0:
                return None                       # prune: the search defers, then asks fallback
            return ranked[0][1]
        if stream == PLACE_STREAM and decision.kind == "continuous":
            return self._next_placement(step, decision, tried, rng)
        if stream == BASE_STREAM and decision.kind == "continuous":
            return self._next_base(step, decision, bindings, tried, rng)
        return _RANDOM.propose(step, decision, bindings, tried, rng)

    def fallback(self, step, decision, bindings: Mapping[str, Any], tried: Sequence[Any],
                 rng: np.random.Generator) -> Any:
        if getattr(step, "stream", "") != DIRECTION_STREAM:
            untried = [c for c in decision.choices if c not in tried]
            return untried[0] if untried else None
        ranked = self._rank_directions(step, decision, tried)
        return ranked[0][1] if ranked else None

    # ------------------------------------------------------------ directions
    def _rank_directions(self, step, decision, tried) -> list[tuple[float, Any]]:
        """(the pick's probability, direction) of the untried directions, best first by that
        probability times the odds of setting the box down with it where the branch's later
        steps do (lookahead.py); the pick's alone decides a prune."""
        untried = [c for c in decision.choices if c not in tried]
        obj = _object(step)
        try:
            scores = self.direction_scores(obj)
        except (KeyError, AttributeError):
            return [(1.0, c) for c in untried]    # not a box we know: no opinion, keep the order
        picks = [(scores.get(str(c), 0.0), c) for c in untried]
        return rank_directions(picks, self._placing_odds(obj) if worth_looking(picks, self.threshold) else {},
                               self.threshold)

    def _placing_odds(self, obj: str) -> dict[str, float]:
        surfaces = tuple(later_surfaces(self._later, obj, self._surfaces))
        if not surfaces:
            return {}
        skey, _ = self.scene()
        key = (skey, obj, surfaces)
        odds = self._odds.get(key)
        if odds is None:
            odds = self._odds[key] = placing_odds(self, obj, surfaces)
        return {str(d): float(p) for d, p in zip(DIRECTIONS, odds)}

    # ------------------------------------------------------------ base positions
    def _next_base(self, step, decision, bindings, tried, rng) -> np.ndarray:
        obj = _object(step)
        grasp = _grasp(step, bindings)
        if grasp is None or self.world.kinds.get(obj) != "box" or decision.dim != 3:
            return rng.random(decision.dim)
        place = _placement(step, bindings, obj)
        held = self.world.held is not None and self.world.held[0] == obj
        if place is None and held:
            # Set down at no sampled Placement: put back where it started (a goal (AtPose B
            # p-B)), or a pose this policy cannot see (the box is not in the scene now).
            place = _put_back(step, bindings, obj, self.world.spec)
            if place is None:
                return rng.random(decision.dim)
        if place is not None and place.surface not in self._surfaces and self.world.kinds.get(place.surface) != "box":
            # A task's own pose of the held box (over a cup, not on a table, region or box):
            # the base network was never shown such a scene, so no opinion. On a box (a stack
            # placement) the scene now has the held box standing on it (scene_now).
            return rng.random(decision.dim)
        skey, _ = self.scene(place)
        key = (skey, obj, grasp.direction, grasp.pose)
        ranked = self._ranked.get(key)
        if ranked is None:
            ranked = self._ranked[key] = self.rank_bases(obj, grasp, rng, place)
        s = self.rankings.first_untried(key, ranked, tried)
        return s.copy() if s is not None else rng.random(3)

    def _next_placement(self, step, decision, tried, rng) -> np.ndarray:
        """Placement seeds, best first by scene_now.placement_scores (geometry of the scene now)."""
        if decision.dim != 3 or len(step.inputs) < 2:
            return rng.random(decision.dim)
        obj, surface = str(step.inputs[0]), str(step.inputs[1])
        skey, spec = self.scene()
        key = ("place", skey, obj, surface)
        ranked = self._ranked.get(key)
        if ranked is None:
            seeds = rng.random((self.candidates, 3))
            score = placement_scores(spec, obj, self.world.sizes[obj], surface, seeds)
            order = np.argsort(-score, kind="stable")
            ranked = self._ranked[key] = room_first(self.world, self.streams, self.floor, obj, surface,
                                                    seeds, order, score)
        s = self.rankings.first_untried(key, ranked, tried)
        return s.copy() if s is not None else rng.random(3)

    def base_seeds_to_poses(self, obj: str, grasp, seeds: np.ndarray, place=None) -> np.ndarray | None:
        return ring_poses(self.streams, obj, grasp, seeds, place)

    @property
    def floor(self):
        """The floor-standing rectangles of the scene (reach.floor_rects), computed once."""
        if self._floor is None:
            self._floor = floor_rects(self.world.spec)
        return self._floor

    def score_bases(self, obj: str, grasp, seeds: np.ndarray, place=None) -> np.ndarray:
        """Predicted probability that sample-base-position and IK succeed, per seed: for a
        placement, on the scene with the box standing where it is to be set down (the same
        arm, grasp and surroundings as picking it up from there)."""
        poses = self.base_seeds_to_poses(obj, grasp, seeds, place)
        if poses is None:
            return np.zeros(len(seeds))
        skey, spec = self.scene(place)
        env = self._surroundings(skey, spec, obj)
        box = spec.box(obj)
        d = grasp.direction
        feats = candidate_features(in_box_frame(box.pose, poses), tcp_in_target(self.world, obj, grasp),
                                   spec.bottom(box), d, env, grasp_yaw(d, box.size))
        di = DIRECTIONS.index(d)
        reach = self.reach(skey, spec, obj)
        return self.models.base_probs(di, base_inputs(feats, np.broadcast_to(reach[di], (len(feats), reach.shape[1]))))

    def straight_free(self, poses: np.ndarray) -> np.ndarray:
        """(n,) whether the robot can drive from its current base to each world pose (n, 3) in
        a straight line (x, y and yaw interpolated, as plan-free-motion tries first): the
        footprint at DRIVE_STEP intervals against the floor-standing rectangles."""
        rects = self.floor
        start = np.asarray(self.world.base, dtype=np.float64)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        dyaw = (poses[:, 2] - start[2] + math.pi) % (2 * math.pi) - math.pi
        dist = np.hypot(poses[:, 0] - start[0], poses[:, 1] - start[1])
        steps = np.maximum(1, np.ceil(np.maximum(dist / DRIVE_STEP, np.abs(dyaw) / 0.1))).astype(int)
        owner = np.repeat(np.arange(len(poses)), steps + 1)
        # np.linspace(0, 1, k + 1) for every pose at once, to the bit: j * (1 / k), last 1.0.
        first = np.concatenate(([0], np.cumsum(steps + 1)[:-1]))
        t = (np.arange(len(owner)) - first[owner]) * (1.0 / steps)[owner]
        t[first + steps] = 1.0
        pts = np.stack([start[0] + t * (poses[owner, 0] - start[0]), start[1] + t * (poses[owner, 1] - start[1]),
                        start[2] + t * dyaw[owner]], axis=1)
        hit = overlaps_near(pts, rects)     # ~9 000 points a call: the near pairs only
        return ~np.bincount(owner, weights=hit, minlength=len(poses)).astype(bool)

    def rank_bases(self, obj: str, grasp, rng: np.random.Generator, place=None) -> list[np.ndarray]:
        seeds = rng.random((self.candidates, 3))
        score = self.score_bases(obj, grasp, seeds, place)
        poses = self.base_seeds_to_poses(obj, grasp, seeds, place)
        if poses is not None:
            score = score * np.where(self.straight_free(poses), 1.0, DETOUR_DISCOUNT)
        order = np.argsort(-score, kind="stable")
        # Greedy spread: a seed goes first when it is at least MIN_SEED_SPREAD (max norm) from
        # every seed kept before it; keeping one rules out its near neighbours at once.
        near = np.abs(seeds[:, None, :] - seeds[None, :, :]).max(axis=2) < MIN_SEED_SPREAD
        blocked = np.zeros(len(seeds), dtype=bool)
        first, later = [], []
        for i in order:
            if blocked[i]:
                later.append(seeds[i])
            else:
                first.append(seeds[i])
                blocked |= near[i]
        return first + later


def _object(step) -> str:
    inputs = getattr(step, "inputs", None) or getattr(step, "args", ())
    return str(inputs[0]) if inputs else ""


def _placement(step, bindings, obj: str):
    """The Placement a base is sampled for (the held box set down there), or None."""
    from treetamp.world.types import Placement

    for name in getattr(step, "inputs", ()):
        v = bindings.get(name)
        if isinstance(v, Placement) and v.obj == obj:
            return v
    return None


def _put_back(step, bindings, obj: str, spec):
    """The box's initial pose as a Placement when the step's inputs name it (`p-BOX`, the
    put-back of an (AtPose BOX p-BOX) goal), else None."""
    from treetamp.world.goals import initial_pose_name
    from treetamp.world.types import Placement

    name = initial_pose_name(obj)
    if not any(str(n) == name or bindings.get(n) == name for n in getattr(step, "inputs", ())):
        return None
    b = spec.box(obj)
    return Placement(obj, b.on, b.pose[0], b.pose[1], spec.bottom(b) + b.size[2] / 2, b.pose[2])


def _grasp(step, bindings):
    from treetamp.world.types import Grasp

    for name in getattr(step, "inputs", ()):
        v = bindings.get(name)
        if isinstance(v, Grasp):
            return v
    return None
