"""An example task outside the package: pour from one box (a jug) over another (a cup).

    treetamp solve examples/pour/scene.yaml              # the scene names this task
    treetamp solve open-demo --task examples/pour        # any scene; goal (Poured A B) needed

Everything is public API: a Task with its PDDL, one stream (a Sampler over the pour pose's
yaw), the action's World update, and its replay for the validator.
"""
from __future__ import annotations

import math
from pathlib import Path

from treetamp.engine import Sampler
from treetamp.tasks import Task
from treetamp.world.types import Placement

HERE = Path(__file__).resolve().parent
CLEARANCE = 0.06          # m between the cup's top and the jug's bottom


def pour_pose(robot, jug: str, cup: str, seed):
    """The jug held above the cup, turned by the seed."""
    world = robot.world
    m = world.object_matrix(cup)
    cup_top = m[2, 3] + world.sizes[cup][2] / 2
    z = cup_top + CLEARANCE + world.sizes[jug][2] / 2
    yaw = -math.pi + 2 * math.pi * float(seed[0])
    return (Placement(jug, cup, float(m[0, 3]), float(m[1, 3]), z, yaw),)


def pourable(spec) -> list[str]:
    """Every box may be poured over every other box that a goal names."""
    from treetamp.world.goals import parse_goal

    return [f"(Pourable {f[1]} {f[2]})" for f in parse_goal(spec.goal) if f[0] == "poured"]


def stream_map(robot):
    return {"sample-pour-pose": Sampler(lambda a, b, seed: pour_pose(robot, a, b, seed), dim=1)}


def actions(robot):
    def pour(jug, cup, pose, grasp, base, arm, traj):
        robot.world.apply_arm(arm.joints)      # the arm ends over the cup; the jug stays held
    return {"pour": pour}


def replay(jug, cup, pose, grasp, base, arm, traj):
    return [traj]                              # the validator replays the arm's way there


task = Task(name="pour", description="pour from one box over another: goal (Poured A B)",
            domain=HERE / "domain.pddl", streams=HERE / "stream.pddl", stream_map=stream_map,
            facts=pourable, actions=actions, replay={"pour": replay})
