"""A plan checked the two ways its goal facts can be: in the replayed world, and symbolically.

`plan_segments` turns a plan into the motions world/validate.py replays (base paths, arm
paths, attach/detach), through the robot's replay of move/pick/place and the task's
`replay` entries; an action neither knows is an error, never skipped. The geometric goal
facts (Holding, On, AtPose) are checked in the replayed world; every other goal fact of
the task (Cleaned, Cooked, ...) by applying the plan's actions' effects to the initial
facts (`symbolic_problems`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from treetamp.lang.ast import Param
from treetamp.lang.semantics import FactIndex, Objects, derive, fact, successor
from treetamp.tasks.robot import BASE_ACTIONS, replay_base
from treetamp.tasks.task import Task
from treetamp.world.goals import GEOMETRIC, parse_goal, show


class ReplayError(Exception):
    """A plan action the validator cannot replay."""


def plan_segments(plan, task: Task, arm0: tuple | None = None) -> list:
    """The replayable motions of a plan (PlanAction name, args), in order. `arm0`: the arm's
    starting configuration (a re-pick where the arm already is needs no motion)."""
    own = {k.lower(): v for k, v in task.replay.items()}
    segs: list = []
    arm = arm0
    for name, args in plan:
        if name in own:
            got = list(own[name](*args) or ())
            segs += got
            for s in got:                      # an arm path the task replays moves the arm
                if hasattr(s, "path") and not hasattr(s, "waypoints"):
                    arm = tuple(s.path[-1])
        elif name in BASE_ACTIONS:
            got, arm = replay_base(name, args, arm)
            segs += got
        else:
            raise ReplayError(f"action {name!r} has no replay: the task {task.name!r} must give "
                              "Task(replay={...}) for it")
    return segs


def symbolic_problems(domain, pddl, steps, goal: str) -> list[str]:
    """The non-geometric goal facts that the plan's symbolic effects do not make true.

    `steps`: the plan's ground actions over the problem's names (engine placeholders
    included), `pddl` the problem whose init they start from."""
    wanted = [f for f in parse_goal(goal) if f[0] not in GEOMETRIC]
    if not wanted:
        return []
    names = {o.name for o in pddl.objects} | {c.name for c in domain.constants}
    for _, args in steps:
        names.update(args)
    objects = Objects((Param(n) for n in sorted(names)), domain.types)
    facts = FactIndex(fact(a) for a in pddl.init)
    for name, args in steps:
        facts = successor(domain, name, tuple(args), facts, objects)
    facts = derive(domain.axioms, facts, objects)
    return [f"goal {show(f)} does not hold after the plan's effects" for f in wanted
            if tuple(f) not in facts]


@dataclass(frozen=True)
class Check:
    """What the validator found: `ok` when every motion replayed clean and every goal fact
    held (in the world, or by the plan's effects)."""

    ok: bool
    problems: list[str] = field(default_factory=list)


def check_plan(spec, task: Task, domain, pddl, solution, world=None) -> tuple[Check, list]:
    """Replay a solved plan (engine Solution) in a fresh scene and check its goal facts.
    Returns the check and the motions replayed (what viz draws)."""
    from treetamp.world.validate import validate_plan

    try:
        segments = plan_segments(solution.plan, task, _tucked())
    except ReplayError as exc:
        return Check(False, [str(exc)]), []
    rep = validate_plan(spec, segments, world=world)
    steps = [(step.action, step.args) for step, _ in solution.result.plan]
    problems = list(rep.problems) + symbolic_problems(domain, pddl, steps, spec.goal)
    return Check(not problems, problems), segments


def _tucked() -> Any:
    from treetamp.world.robot import TUCKED

    return tuple(TUCKED)
