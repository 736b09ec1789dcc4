"""Solves a scene on the robot: `solve(scene, task=...) -> SolveResult`.

The robot is one client of the engine: the scene and its task become an engine problem
(tasks/build.py: robot + task PDDL, the robot's and the task's stream maps, the World and
its action updates), `engine.solve` runs the one search, and the plan is replayed and
checked in a fresh simulator (tasks/replay.py). The only module that knows both the
symbolic side (lang, skeleton, search, engine) and the physical side (world, streams).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from treetamp.search.config import SearchConfig

POLICIES = ("random", "learned")
MAX_K = 160          # skeletons K* may be asked for in one round (rounds: k, 2k, ... MAX_K)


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
    task: str = "pick"

    def to_json(self) -> dict:
        out = {"scene": self.scene, "task": self.task, "policy": self.policy, "seed": self.seed, "solved": self.solved,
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
    from treetamp.world.types import ArmConf, ArmTraj, BaseConf, BaseTraj, Grasp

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


def solve(scene, policy: str = "learned", seed: int = 0, time_limit: float = 60.0, k: int = 10,
          config: SearchConfig | None = None, validate: bool = True, keep_tree: bool = False,
          task=None) -> SolveResult:
    """Plan a scene end to end in a fresh simulator: load, skeletons, tree search, replay check.

    `scene` is a built-in name, a scenario file path, or a SceneSpec; `task` a registered
    task's name, a path to a task module or folder, or a Task (default: the scene's
    `task:`, else pick/place). For many problems in one process,
    `treetamp.session.Session` keeps the simulator and skips the robot's load.
    """
    from treetamp.world.sim import World

    t0 = time.perf_counter()
    spec = load_spec(scene)
    check_policy(policy)
    the_task = resolve_task(spec, task)
    world = World(spec)
    try:
        return solve_in(world, spec, t0, policy, seed, time_limit, k, config, validate, keep_tree,
                        task=the_task)
    finally:
        world.close()


def load_spec(scene):
    from treetamp.world.scenario import load_scenario

    return load_scenario(scene) if isinstance(scene, (str, Path)) else scene


def resolve_task(spec, task=None):
    """The Task a scene is solved under, its goal checked against the task's domain."""
    from treetamp.tasks.build import check_goal
    from treetamp.tasks.task import get_task

    base = Path(spec.source).parent if spec.source and not spec.source.startswith("<") else None
    the_task = get_task(task if task else spec.task, base_dir=base)
    check_goal(spec, the_task)
    return the_task


def solve_in(world, spec, t0: float, policy: str = "learned", seed: int = 0, time_limit: float = 60.0,
             k: int = 10, config: SearchConfig | None = None, validate: bool = True,
             keep_tree: bool = False, check_world=None, views=None, task=None) -> SolveResult:
    """The solve of `spec` in a World already holding it; `t0` is when loading began.

    `check_world` (another World, reloaded for the replay) replaces the fresh one the
    validation would load; `views` is a session's memo of the learned policy's views (see
    LearnedPolicy)."""
    from treetamp.engine.solve import solve as engine_solve
    from treetamp.search.export import tree_to_dict
    from treetamp.streams.place import PlaceStreams
    from treetamp.tasks.build import robot_problem
    from treetamp.tasks.replay import check_plan
    from treetamp.tasks.robot import Robot

    the_task = task if task is not None else resolve_task(spec)
    search_policy = None
    cfg = config or SearchConfig()
    try:
        streams = PlaceStreams(world)
        search_policy = make_policy(policy, world, streams, views=views)
        t_load = time.perf_counter()
        rp = robot_problem(spec, the_task, Robot(world, streams, spec))
        sol = engine_solve(rp.problem, search_policy, seed=seed, time_limit=time_limit, k=k,
                           config=cfg, max_k=MAX_K, skeletons=rp.skeletons(cfg.failure_guided),
                           started=t0)
        t_search = time.perf_counter()
        counters = world.counters
    finally:
        if search_policy is not None and hasattr(search_policy, "close"):
            search_policy.close()
    result = sol.result
    if sol.removable is not None:
        sol.removable()        # fills st["removable"]; a report, after the solve's clock
    validated, problems, segments = False, [], []
    if sol.solved and validate:
        check, segments = check_plan(spec, the_task, rp.problem.domain, rp.problem.pddl, sol,
                                     world=check_world)
        validated, problems = check.ok, check.problems
    t_end = time.perf_counter()
    st = sol.stats
    plan = [{"name": a.name, "args": [_value_json(v) for v in a.args]} for a in (sol.plan or [])]
    return SolveResult(
        scene=spec.name, policy=search_policy.name, seed=seed, solved=sol.solved,
        validated=validated, plan=plan,
        time_s={"total": round(t_search - t0, 4), "load": round(t_load - t0, 4),
                "skeleton": st["skeleton_s"], "search": st["search_s"],
                "validate": round(t_end - t_search, 4)},
        stats={"iterations": st["iterations"], "nodes": st["nodes"],
               "skeletons": st["skeletons"], "skeletons_opened": st["skeletons_opened"],
               "planner_calls": st["planner_calls"],
               "ik_calls": counters.ik_calls, "collision_checks": counters.collision_checks,
               "removable": st.get("removable", 0)},
        failure=sol.failures, stop_reason=sol.stop_reason, problems=problems,
        directions=explain_directions(result.root), segments=segments,
        tree=tree_to_dict(result) if keep_tree else None, task=the_task.name)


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
