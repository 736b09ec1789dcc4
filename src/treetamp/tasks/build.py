"""A scene and a task -> the engine problem the robot solves, and its skeleton tiers.

Public helpers for task authors: `check_goal(spec, task)` (the scene's goal against the
task's domain, InputError at the goal's file:line:col) and `robot_problem(spec, task,
robot)` (the engine Problem: robot + task PDDL, the scene's facts, both stream maps, the
World and its action updates).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

from treetamp.errors import InputError
from treetamp.lang.pddl import parse_problem
from treetamp.tasks import robot as R
from treetamp.tasks.task import Task


def check_goal(spec, task: Task) -> None:
    """InputError at the goal's file:line:col when a fact is not one of the task's domain
    (unknown predicate, wrong arity), names an unknown object, or contradicts another."""
    from treetamp.world.goals import goal_problems

    domain, streams = R.scene_files(task, spec)
    predicates = {p: len(ps) for p, ps in domain.predicates.items()}
    problems = goal_problems(spec, predicates)
    if problems:
        off, message = problems[0]
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        raise spec.goal_error(off, message + more)


def task_facts(spec, task: Task) -> tuple[str, ...]:
    return tuple(task.facts(spec)) if task.facts is not None else ()


@dataclass
class RobotProblem:
    """The engine problem of a scene under a task, and the skeleton tiers' problems."""

    problem: Any                 # engine Problem (tier 0's PDDL; Placeable facts are static)
    tiers: list                  # Placeable maps: the goal's own moves, then setting boxes aside
    parse: Any                   # Placeable map -> the PDDL problem of that tier

    def skeletons(self, need_blame: bool):
        """The engine.solve `skeletons=` factory: the tiers as one source (engine.tiers.Tiers).
        The second tier (every box may be set aside) opens when the first is exhausted and, with
        the failure-guided rule, a failure has blamed a box in the way."""
        from treetamp.engine.skeletons import SkeletonSource
        from treetamp.engine.tiers import Tiers

        def make(problem, pddl, decided, fluents, k, max_k, max_levels, budget):
            def tier(placeable):
                pd = pddl if placeable is self.tiers[0] else self.parse(placeable)
                return SkeletonSource(problem, pd, decided, fluents, k, max_k, max_levels, budget)
            rest = [functools.partial(tier, t) for t in self.tiers[1:]]
            return Tiers([tier(self.tiers[0])] + rest, need_blame=need_blame)
        return make


def robot_problem(spec, task: Task, robot: "R.Robot") -> RobotProblem:
    """The engine problem of `spec` under `task`, its streams over `robot`'s World."""
    from treetamp.engine.problem import problem_from_pddl

    check_goal(spec, task)
    domain, sfile = R.scene_files(task, spec)
    extra = task_facts(spec, task)
    tiers = [R.placements(spec, False), R.placements(spec, True)]
    extra_placeable = _placeable_facts(extra)
    for t in tiers:
        for box, surfaces in extra_placeable.items():
            t[box] = tuple(dict.fromkeys(t.get(box, ()) + surfaces))
    extra = tuple(f for f in extra if not _is_placeable(f))
    if tiers[0] == tiers[1]:
        tiers = tiers[1:]

    def parse(placeable):
        # Boxes nothing names get (Graspable B) in the last tier only (robot.goal_boxes).
        only = R.goal_boxes(spec, placeable, extra) if len(tiers) > 1 and placeable is not tiers[-1] else None
        text = R.problem_text(spec, domain.name, placeable, extra, graspable=only)
        try:
            return parse_problem(text, domain, f"{spec.name} ({task.name} problem)", sfile)
        except InputError as exc:
            raise InputError(f"the scene's problem under task {task.name}: {exc.message}",
                             spec.source) from None

    first = parse(tiers[0])
    problem = problem_from_pddl(domain, sfile, first, R.stream_map(robot, task),
                                values={"q0": R.base_conf(spec.robot_base)}, world=robot.world,
                                actions=R.actions(robot, task), motion_cost="streams")
    return RobotProblem(problem, tiers, parse)


def _is_placeable(fact: str) -> bool:
    return fact.strip().lower().startswith("(placeable ")


def _placeable_facts(facts) -> dict[str, tuple[str, ...]]:
    """A task's (Placeable BOX SURFACE) facts join both tiers' placements."""
    out: dict[str, tuple[str, ...]] = {}
    for f in facts:
        if _is_placeable(f):
            parts = f.strip()[1:-1].split()
            if len(parts) != 3:
                raise InputError(f"expected (Placeable BOX SURFACE), got {f!r}", "<task facts>")
            out[parts[1]] = out.get(parts[1], ()) + (parts[2],)
    return out
