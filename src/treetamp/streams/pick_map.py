"""The mobile manipulator as one client of the engine: the pick streams as a stream map.

This is the one place a pick stream name meets its Python callable. Each entry is an
engine kind (engine/kinds.py) over PickStreams:

| stream                 | kind                         | why                                        |
|------------------------|------------------------------|--------------------------------------------|
| sample-grasp-direction | ListFn over the five sides, map = the shape check | a discrete decision the policy ranks |
| sample-grasp           | Function, deterministic      | a fixed grasp per direction                |
| sample-base-position   | Sampler(dim=3)               | a continuous decision: the policy's seed -> a base |
| plan-free-motion       | Function(rng, no memo)       | reads the world (what the hand holds)      |
| sample-place-pose      | Sampler(dim=3)               | a continuous decision: seed -> a free stable pose |
| inverse-kinematics     | Function(rng, no memo)       | randomised restarts; retried by the tree   |
| move-free-arm          | Function(rng, no memo)       | RRT-Connect when the direct path is blocked |

Nothing is memoised that reads the simulator's changing state (the hand, later the boxes);
the motions' lengths are the node's motion cost (eq. 2). The streams return their value or
the engine's `Failed` themselves (sample-grasp, sample-place-pose and inverse-kinematics
name the box in the way as culprits, search/blame.py decides whether to blame it), so the
map binds them as they are. The actions update the World: base moved, box attached or
released, so later streams see them.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from treetamp.engine.kinds import Failed, Function, ListFn, Sampler
from treetamp.world.types import DIRECTIONS, base_distance


def _length(traj) -> float:
    return float(getattr(traj, "length", 0.0))


def pick_stream_map(streams) -> dict[str, Any]:
    s = streams
    return {
        "sample-grasp-direction": ListFn(lambda o: list(DIRECTIONS), map=s.grasp_direction, memo=True),
        "sample-grasp": Function(s.grasp, memo=False, deterministic=True),
        "sample-base-position": Sampler(
            lambda o, p, d, g, seed: s.base_position(o, g, np.asarray(seed, dtype=float), p), dim=3),
        "plan-free-motion": Function(s.plan_free_motion, rng=True, memo=False, cost=_length),
        "inverse-kinematics": Function(
            lambda o, p, g, q, rng, fluents=(): s.inverse_kinematics(o, g, q, rng, p),
            rng=True, memo=False, fluents=True),
        "move-free-arm": Function(
            lambda o, p, g, q, a, rng, fluents=(): s.plan_arm_motion(q, a, rng),
            rng=True, memo=False, fluents=True, cost=_length),
        "sample-place-pose": Sampler(
            lambda o, surface, seed: s.placement(o, surface, np.asarray(seed, dtype=float)), dim=3),
        "dist": base_distance,
    }


def _far(a, b) -> bool:
    return max(abs(x - y) for x, y in zip(a, b)) > 1e-6


def pick_actions(world) -> dict[str, Any]:
    """Action name -> its update of the World (arguments as the plan binds them)."""
    def move(q1, q2, traj):
        if getattr(traj, "stow", None) is not None:
            world.apply_arm(traj.stow.path[-1])
        world.apply_base(q2)

    def stale(traj) -> Failed | None:
        # A motion is planned from the arm as it was at its node; bound again in another
        # state (a skeleton reusing its fact) it would start somewhere the arm is not. Ending
        # where the arm already is (a box set down, then picked up again with the same grasp
        # and base: clean, then cook) is no motion at all, and tasks/robot.replay_base skips it.
        start = getattr(traj, "path", None)
        if start and _far(start[0], world.arm) and _far(start[-1], world.arm):
            return Failed("stale-motion", "the arm motion starts where the arm is not")
        return None

    def pick(obj, pose, grasp, q, arm, traj):
        if (why := stale(traj)) is not None:
            return why
        world.apply_arm(arm)
        world.attach(obj, grasp)

    def place(obj, pose, grasp, q, arm, traj):
        if (why := stale(traj)) is not None:
            return why
        world.apply_arm(arm)
        world.detach(obj)

    def unstack(obj, pose, below, grasp, q, arm, traj):
        return pick(obj, pose, grasp, q, arm, traj)

    def stack(obj, pose, below, grasp, q, arm, traj):
        return place(obj, pose, grasp, q, arm, traj)

    return {"move-free-base": move, "pick": pick, "place": place, "unstack": unstack, "stack": stack}


def stack_stream_map(streams) -> dict[str, Any]:
    """The stack extension's stream (data/stack_stream.pddl): a box onto another's top."""
    return {"sample-stack-pose": Sampler(lambda o, below, seed: streams.stack_placement(o, below, seed),
                                         dim=1)}


def putback_stream_map(streams) -> dict[str, Any]:
    """The put-back extension's streams (data/putback_stream.pddl): the robot's IK and arm
    motion, as instances of their own for setting a box down."""
    base = pick_stream_map(streams)
    return {"inverse-kinematics-place": base["inverse-kinematics"],
            "move-holding-arm": base["move-free-arm"]}
