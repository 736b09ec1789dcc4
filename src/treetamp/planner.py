"""Wires a scene, the pick stream map and a policy into the search: `solve(scene) -> SolveResult`.

The only module that knows both the symbolic side (lang, skeleton, search) and the
physical side (world, streams). The streams reach the search through the engine's
StreamMapRunner, as any problem's do; streams/pick_map.py is the stream map.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from treetamp.lang.pddl import load_domain, parse_problem
from treetamp.lang.streams import load_streams
from treetamp.search.config import SearchConfig

DATA = Path(__file__).parent / "data"
POLICIES = ("random", "learned")
MAX_K = 160          # skeletons K* may be asked for in one round (rounds: k, 2k, ... MAX_K)


@functools.lru_cache(maxsize=1)
def pick_files():
    """The pick domain and stream file, parsed once per process (frozen data, ~2 ms a parse)."""
    domain = load_domain(DATA / "pick_domain.pddl")
    return domain, load_streams(DATA / "pick_stream.pddl", domain)


def placements(spec, aside: bool) -> dict[str, tuple[str, ...]]:
    """Where each box may be set down: the surfaces the goal puts it on and, with `aside`,
    the table it stands on (moving it out of the way of another)."""
    from treetamp.world.goals import parse_goal

    out: dict[str, list[str]] = {}
    for f in parse_goal(spec.goal):
        if f[0] == "on":
            out.setdefault(f[1], []).append(f[2])
    if aside:
        tables = {t.name for t in spec.tables}
        for b in spec.boxes:
            if b.on in tables and b.on not in out.get(b.name, ()):
                out.setdefault(b.name, []).append(b.on)
    return {b: tuple(v) for b, v in out.items()}


def scene_problem_text(spec, placeable: dict[str, tuple[str, ...]] | None = None) -> str:
    """The problem of a scene: boxes at their initial poses, the robot at q0, and a
    (Placeable BOX SURFACE) fact for each place a box may be set down."""
    from treetamp.world.goals import on_problem

    placeable = placeable or {}
    objects = ["q0"] + [t.name for t in spec.tables] + [r.name for r in spec.regions]
    facts = ["(BaseConf q0)", "(AtBase q0)", "(HandEmpty)", "(CanMove)", "(= (ManipCost) 1)"]
    facts += [f"(Surface {t.name})" for t in spec.tables] + [f"(Surface {r.name})" for r in spec.regions]
    for b in spec.boxes:
        objects += [b.name, f"p-{b.name}"]
        facts += [f"(Graspable {b.name})", f"(Pose {b.name} p-{b.name})",
                  f"(AtPose {b.name} p-{b.name})", f"(Supported {b.name} p-{b.name} {b.on})"]
        bottom = spec.bottom(b)
        facts += [f"(Supported {b.name} p-{b.name} {r.name})" for r in spec.regions
                  if r.on == b.on and on_problem(spec, b.name, b.pose[0], b.pose[1], bottom, b.pose[2],
                                                 r.name) is None]
        facts += [f"(Placeable {b.name} {s})" for s in placeable.get(b.name, ())]
    return (f"(define (problem {spec.name})\n  (:domain pick)\n  (:objects {' '.join(objects)})\n"
            f"  (:init {' '.join(facts)})\n  (:goal {spec.goal})\n  (:metric minimize (total-cost)))\n")


@dataclass(frozen=True)
class SolveResult:
    scene: str
    policy: str
    seed: int
    solved: bool
    validated: bool
    plan: list[dict]
    time_s: dict[str, float]
    stats: dict[str, int]
    failure: dict[str, dict[str, int]]
    stop_reason: str
    directions: dict[str, dict[str, dict[str, int]]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    tree: dict | None = field(default=None, repr=False)
    # The plan's motions in replay order (BaseTraj, ArmTraj, ("attach", obj, Grasp), ...):
    # what world.validate checks and what viz replays.
    segments: list = field(default_factory=list, repr=False)

    def to_json(self) -> dict:
        out = {"scene": self.scene, "policy": self.policy, "seed": self.seed, "solved": self.solved,
               "validated": self.validated, "plan": self.plan, "time_s": self.time_s,
               "stats": self.stats, "stop_reason": self.stop_reason}
        if not self.solved or self.failure:
            out["failure"] = self.failure
        if not self.solved:
            out["failure_by_direction"] = self.directions
        if self.problems:
            out["validation_problems"] = self.problems
        return out


def _value_json(v: Any) -> Any:
    from treetamp.streams.pick import ArmConf, ArmTraj, BaseConf, BaseTraj, Grasp

    if isinstance(v, BaseConf):
        return {"base": [round(x, 4) for x in v.as_tuple()]}
    if isinstance(v, Grasp):
        return {"grasp": str(v.direction), "approach": v.approach}
    if isinstance(v, ArmConf):
        return {"arm": [round(x, 4) for x in v.joints]}
    if isinstance(v, BaseTraj):
        return {"base_path": len(v.waypoints), "length": round(v.length, 4)}
    if isinstance(v, ArmTraj):
        return {"arm_path": len(v.path), "length": round(v.length, 4)}
    return str(v)


def _segments(plan) -> list:
    """The replayable motions of a plan, in order, for world.validate."""
    segs: list = []
    for action, args in plan:
        if action.action == "move-free-base":
            if getattr(args[2], "stow", None) is not None:
                segs.append(args[2].stow)
            segs.append(args[2])
        elif action.action == "pick":
            segs.append(args[5])
            segs.append(("attach", args[0], args[2]))
        elif action.action == "place":
            segs.append(args[5])
            segs.append(("detach", args[0]))
    return segs


def solve(scene, policy: str = "learned", seed: int = 0, time_limit: float = 60.0, k: int = 10,
          config: SearchConfig | None = None, validate: bool = True, keep_tree: bool = False
          ) -> SolveResult:
    """Plan a scene end to end in a fresh simulator: load, skeletons, tree search, replay check.

    `scene` is a built-in name, a scenario file path, or a SceneSpec. For many problems in
    one process, `treetamp.session.Session` keeps the simulator and skips the robot's load.
    """
    from treetamp.world.sim import World

    t0 = time.perf_counter()
    spec = load_spec(scene)
    check_policy(policy)
    world = World(spec)
    try:
        return solve_in(world, spec, t0, policy, seed, time_limit, k, config, validate, keep_tree)
    finally:
        world.close()


def load_spec(scene):
    from treetamp.world.scenario import load_scenario

    return load_scenario(scene) if isinstance(scene, (str, Path)) else scene


def solve_in(world, spec, t0: float, policy: str = "learned", seed: int = 0, time_limit: float = 60.0,
             k: int = 10, config: SearchConfig | None = None, validate: bool = True,
             keep_tree: bool = False, check_world=None, views=None) -> SolveResult:
    """The solve of `spec` in a World already holding it; `t0` is when loading began.

    `check_world` (another World, reloaded for the replay) replaces the fresh one the
    validation would load; `views` is a session's memo of the learned policy's views (see
    LearnedPolicy)."""
    from treetamp.engine.problem import problem_from_pddl
    from treetamp.engine.runner import StreamMapRunner
    from treetamp.engine.skeletons import SkeletonSource, Tiers
    from treetamp.search.export import tree_to_dict
    from treetamp.search.mcts import search
    from treetamp.streams.pick_map import pick_actions, pick_stream_map
    from treetamp.streams.place import PlaceStreams

    search_policy = None
    try:
        streams = PlaceStreams(world)
        search_policy = make_policy(policy, world, streams, views=views)
        t_load = time.perf_counter()
        domain, sfile = pick_files()
        # Tiers of skeletons (engine.skeletons.Tiers): the goal's own moves first, then, when
        # those are exhausted, every box may also be set aside on its table.
        tiers = [placements(spec, False), placements(spec, True)]
        if tiers[0] == tiers[1]:
            tiers = tiers[1:]

        def pddl(placeable):
            return parse_problem(scene_problem_text(spec, placeable), domain, f"{spec.name} (goal)", sfile)

        first = pddl(tiers[0])
        # The mobile manipulator is one client of the engine: its streams as a stream map,
        # its actions as updates of the World (streams/pick_map.py). Placeable facts are
        # static and only the planner reads them: the first tier's problem serves the runner.
        engine_problem = problem_from_pddl(
            domain, sfile, first, pick_stream_map(streams), values={"q0": _base_conf(spec.robot_base)},
            world=world, actions=pick_actions(world), motion_cost="streams")
        runner = StreamMapRunner(engine_problem)
        budget = max(1.0, time_limit)
        cfg = config or SearchConfig()

        def make_source(placeable):
            pd = first if placeable is tiers[0] else pddl(placeable)
            return SkeletonSource(engine_problem, pd, (), runner.root_facts(), k, MAX_K, 8, budget)

        # Plain widening (failure_guided off) opens the set-aside tier as soon as the first is
        # exhausted; the guided search waits until a failure names a box in the way.
        source = Tiers([make_source(tiers[0])] + [functools.partial(make_source, t) for t in tiers[1:]],
                       need_blame=cfg.failure_guided)
        source.sources[0].plan_round()
        t_skel = time.perf_counter()
        rng = np.random.default_rng(seed)
        remaining = max(0.0, time_limit - (t_skel - t0))
        result = search(source, runner, search_policy, rng, cfg, time_limit=remaining)
        t_search = time.perf_counter()
        counters = world.counters
    finally:
        if search_policy is not None and hasattr(search_policy, "close"):
            search_policy.close()
    validated, problems = False, []
    segments = _segments(result.plan) if result.solved else []
    if result.solved and validate:
        from treetamp.world.validate import validate_plan

        rep = validate_plan(spec, segments, world=check_world)
        validated, problems = rep.ok, list(rep.problems)
    t_end = time.perf_counter()
    failure: dict[str, dict[str, int]] = {}
    for (stream, reason), n in sorted(result.failures.items()):
        failure.setdefault(stream, {})[reason] = n
    plan = [{"name": a.action, "args": [_value_json(v) for v in args]} for a, args in result.plan]
    return SolveResult(
        scene=spec.name, policy=search_policy.name, seed=seed, solved=result.solved,
        validated=validated, plan=plan,
        time_s={"total": round(t_search - t0, 4), "load": round(t_load - t0, 4),
                "skeleton": round(t_skel - t_load, 4), "search": round(t_search - t_skel, 4),
                "validate": round(t_end - t_search, 4)},
        stats={"iterations": result.iterations, "nodes": result.nodes,
               "skeletons": source.seen, "skeletons_opened": result.skeletons_opened,
               "planner_calls": source.planner_calls,
               "ik_calls": counters.ik_calls, "collision_checks": counters.collision_checks},
        failure=failure, stop_reason=result.stop_reason, problems=problems,
        directions=explain_directions(result.root), segments=segments,
        tree=tree_to_dict(result) if keep_tree else None)


def explain_directions(root) -> dict[str, dict[str, dict[str, int]]]:
    """For each grasp direction tried: at which stream its attempts failed, and why.

    Answers "why no plan" for an unreachable target: every direction, each with the stream
    that stopped it (the failure reasons of all terminals below that direction's edge).
    """
    from treetamp.streams.pick import Direction

    out: dict[str, dict[str, dict[str, int]]] = {}
    for node in root.walk():
        if not node.is_terminal or node.failure is None:
            continue
        direction = None
        up = node
        while up is not None and direction is None:
            if isinstance(up.decision, Direction):
                direction = str(up.decision)
            up = up.parent
        if direction is None:
            continue
        f = node.failure
        reasons = out.setdefault(direction, {}).setdefault(f.step, {})
        reasons[f.reason] = reasons.get(f.reason, 0) + 1
    order = [str(d) for d in Direction]
    return {d: out[d] for d in order if d in out}


def _base_conf(base):
    from treetamp.streams.pick import BaseConf

    return BaseConf(*map(float, base))


def check_policy(name: str) -> None:
    from treetamp.errors import InputError

    if name not in POLICIES:
        raise InputError(f"unknown policy {name!r}; expected one of {', '.join(POLICIES)}",
                         "<command line>")


def make_policy(name: str, world, streams, views=None):
    """The decision policy; the learned one looks at this world through the process's
    height-map renderer (and a session's memo of `views`)."""
    check_policy(name)
    if name == "learned":
        from treetamp.heuristics.policy import LearnedPolicy

        return LearnedPolicy(world, streams, views=views)
    from treetamp.search.policies import RandomPolicy

    return RandomPolicy()
