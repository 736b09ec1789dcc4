"""The mobile manipulator as one client of the engine: the pick streams as a stream map.

This is the one place a pick stream name meets its Python callable. Each entry is an
engine kind (engine/kinds.py) over PickStreams:

| stream                 | kind                         | why                                        |
|------------------------|------------------------------|--------------------------------------------|
| sample-grasp-direction | ListFn over the five sides, map = the shape check | a discrete decision the policy ranks |
| sample-grasp           | Function, deterministic      | a fixed grasp per direction                |
| sample-base-position   | Sampler(dim=3)               | a continuous decision: the policy's seed -> a base |
| plan-free-motion       | Function(rng, no memo)       | reads the world (what the hand holds)      |
| inverse-kinematics     | Function(rng, no memo)       | randomised restarts; retried by the tree   |
| move-free-arm          | Function(rng, no memo)       | RRT-Connect when the direct path is blocked |

Nothing is memoised that reads the simulator's changing state (the hand, later the boxes);
the motions' lengths are the node's motion cost (eq. 2). The actions update the World:
base moved, box attached or released, so later streams see them.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from treetamp.engine.kinds import Failed, Function, ListFn, Sampler
from treetamp.world.types import DIRECTIONS, StreamFailure, base_distance


def _out(value: Any):
    """A stream's value as engine outputs, a StreamFailure as the engine's Failed."""
    if isinstance(value, StreamFailure):
        return Failed(value.reason, value.detail)
    return (value,)


def _length(traj) -> float:
    return float(getattr(traj, "length", 0.0))


def pick_stream_map(streams) -> dict[str, Any]:
    s = streams
    return {
        "sample-grasp-direction": ListFn(lambda o: list(DIRECTIONS),
                                         map=lambda o, d: _out(s.grasp_direction(o, d)), memo=True),
        "sample-grasp": Function(lambda o, d: _out(s.grasp(o, d)), memo=False, deterministic=True),
        "sample-base-position": Sampler(
            lambda o, p, d, g, seed: _out(s.base_position(o, g, np.asarray(seed, dtype=float))), dim=3),
        "plan-free-motion": Function(lambda q1, q2, rng: _out(s.plan_free_motion(q1, q2, rng)),
                                     rng=True, memo=False, cost=_length),
        "inverse-kinematics": Function(
            lambda o, p, g, q, rng, fluents=(): _out(s.inverse_kinematics(o, g, q, rng)),
            rng=True, memo=False, fluents=True),
        "move-free-arm": Function(
            lambda o, p, g, q, a, rng, fluents=(): _out(s.plan_arm_motion(q, a, rng)),
            rng=True, memo=False, fluents=True, cost=_length),
        # Placements are the rearrangement issue's: without (Placeable ...) facts in the
        # problem this stream has no instance, so it is never called.
        "sample-place-pose": Function(
            lambda o, surface: Failed("unsupported", "placing is not implemented yet"), memo=False),
        "dist": base_distance,
    }


def pick_actions(world) -> dict[str, Any]:
    """Action name -> its update of the World (arguments as the plan binds them)."""
    def move(q1, q2, traj):
        world.apply_base(q2)

    def pick(obj, pose, grasp, q, arm, traj):
        world.apply_arm(arm)
        world.attach(obj, grasp)

    def place(obj, pose, grasp, q, arm, traj):
        world.apply_arm(arm)
        world.detach(obj)

    return {"move-free-base": move, "pick": pick, "place": place}
