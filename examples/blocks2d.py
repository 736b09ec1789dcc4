"""Blocks on a line, moved between regions by a suction gripper on a 1-D track.

    python examples/blocks2d.py                  # two blocks into the goal region
    python examples/blocks2d.py --variant blocked  # the goal region holds a block: move it out first

Poses and gripper positions are numpy arrays (unhashable values work as objects). The
streams: a pose generator per (block, region) (a continuous decision of the tree), a
region test, the gripper position over a pose (a function), a motion along the track that
sees the current block positions (a fluent stream), a collision test, and the travelled
distance as the move cost.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from treetamp.engine import Generator, make_problem, solve

HERE = Path(__file__).parent
WIDTH = 2.0                               # every block is WIDTH wide
REGIONS = {"table": (-10.0, 10.0), "goal": (4.0, 9.0)}
HOME = np.array([-6.0, 4.0])              # the gripper's start on the track (x, height)
TRACK = 4.0


def interval(p: np.ndarray) -> tuple[float, float]:
    return float(p[0]) - WIDTH / 2, float(p[0]) + WIDTH / 2


def pose_gen(rng: np.random.Generator):
    def gen(block: str, region: str):
        lo, hi = REGIONS[region]
        while True:
            yield (np.array([rng.uniform(lo + WIDTH / 2, hi - WIDTH / 2), 0.0]),)
    return gen


def inside(block: str, pose: np.ndarray, region: str) -> bool:
    lo, hi = REGIONS[region]
    a, b = interval(pose)
    return lo <= a and b <= hi


def grasp_conf(block: str, pose: np.ndarray):
    return (np.array([pose[0], TRACK]),)


def plan_motion(q1: np.ndarray, q2: np.ndarray, fluents=()):
    carried = [f[1] for f in fluents if f[0] == "holding"]
    return ({"path": [q1, q2], "carrying": carried[0] if carried else None},)


def cfree(b1: str, p1: np.ndarray, b2: str, p2: np.ndarray) -> bool:
    if b1 == b2:
        return True
    (a1, e1), (a2, e2) = interval(p1), interval(p2)
    return e1 <= a2 or e2 <= a1


def distance(q1: np.ndarray, q2: np.ndarray) -> float:
    return 1.0 + float(np.abs(q2 - q1).sum())


def problem(variant: str = "tight", seed: int = 0):
    """The problem and the initial block poses (for `replay`)."""
    rng = np.random.default_rng(seed)
    if variant == "tight":
        blocks = {"a": np.array([-2.0, 0.0]), "b": np.array([-5.0, 0.0])}
        goal_blocks = ["a", "b"]
    elif variant == "blocked":
        blocks = {"a": np.array([-2.0, 0.0]), "b": np.array([6.5, 0.0])}
        goal_blocks = ["a"]
    else:
        raise ValueError(f"unknown variant {variant!r}; expected tight or blocked")
    init = [("HandEmpty",), ("CanMove",), ("Conf", HOME), ("AtConf", HOME), ("=", ("GraspCost",), 1)]
    init += [("Region", r) for r in REGIONS]
    for b, p in blocks.items():
        init += [("Block", b), ("Pose", b, p), ("AtPose", b, p)]
    goal = ("and", *[("In", b, "goal") for b in goal_blocks], ("AtConf", HOME))
    stream_map = {
        "sample-pose": Generator(pose_gen(rng)),
        "inside": inside,                 # no outputs: a test
        "grasp-conf": grasp_conf,         # a function
        "plan-motion": plan_motion,       # a function; its :fluents come as fluents=[...]
        "cfree": cfree,
        "distance": distance,             # the (:function (Distance ...)) value
    }
    p = make_problem(HERE / "blocks2d_domain.pddl", HERE / "blocks2d_stream.pddl", init, goal, stream_map)
    return p, blocks, goal_blocks


def replay(plan, blocks: dict, goal_blocks) -> list[str]:
    """What is wrong with `plan`, replayed on the line: [] for a valid plan."""
    poses = dict(blocks)
    held, q, problems = None, HOME, []
    for name, args in plan:
        if name == "move":
            q = args[2]
        elif name == "pick":
            b, p, gq = args
            if held is not None or b not in poses or not np.allclose(poses[b], p) or not np.allclose(q, gq):
                problems.append(f"bad pick of {b}")
            held = b
            poses.pop(b, None)
        elif name == "place":
            b, p, gq = args
            if held != b or not np.allclose(q, gq):
                problems.append(f"bad place of {b}")
            if any(not cfree(b, p, o, po) for o, po in poses.items()):
                problems.append(f"{b} placed onto another block")
            poses[b], held = p, None
    for b in goal_blocks:
        if b not in poses or not inside(b, poses[b], "goal"):
            problems.append(f"{b} is not in the goal region")
    if not np.allclose(q, HOME):
        problems.append("the gripper is not back home")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="tight", choices=["tight", "blocked"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=30.0)
    args = ap.parse_args(argv)
    prob, blocks, goal_blocks = problem(args.variant, args.seed)
    sol = solve(prob, seed=args.seed, time_limit=args.time_limit)
    if not sol.solved:
        print(f"no plan ({sol.stop_reason}); failures by stream: {sol.failures}")
        return 1
    for i, (name, a) in enumerate(sol.plan, 1):
        shown = [x if isinstance(x, str) else (np.round(x, 2).tolist() if isinstance(x, np.ndarray) else "traj")
                 for x in a]
        print(f"{i:2d}. {name} {shown}")
    print(f"cost {sol.cost:.2f} | {sol.stats['time_s']:.3f} s | skeletons opened "
          f"{sol.stats['skeletons_opened']} | stream calls {sol.stats['calls']}")
    problems = replay(sol.plan, blocks, goal_blocks)
    print("replay:", "ok" if not problems else "; ".join(problems))
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
