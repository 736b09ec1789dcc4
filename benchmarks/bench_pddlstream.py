"""PDDLStream's own 2-D problems (continuous_tamp `tight`, `blocked`) through treetamp.pddlstream.

    python benchmarks/bench_pddlstream.py --pddlstream /tmp/pddlstream-peer --problems tight blocked --seeds 10

Its domain.pddl, stream.pddl and stream functions (examples/continuous_tamp/primitives.py)
are loaded from the PDDLStream tree given, unchanged; only the imports of its run.py's
`pddlstream_from_tamp` / `create_problem` change, to treetamp.pddlstream (written out
below, as a user switching would). Each solve's plan is replayed with PDDLStream's own
`apply_action` and checked against the goal. Each seed runs in a fresh process, unless
--warm; with --cold each process also gets an empty K* answer cache (a first run on a
fresh machine), otherwise they share the user's cache.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from itertools import product
from pathlib import Path


def build(P, tamp_problem, ps):
    """run.py's create_problem + pddlstream_from_tamp, imports changed to treetamp.pddlstream."""
    import numpy as np

    initial = tamp_problem.initial
    init = [ps.Equal(("Cost",), 1.0), ps.Equal((ps.TOTAL_COST,), 0)] + \
        [("Stove", r) for r in P.STOVE_NAMES if r in tamp_problem.regions] + \
        [("Placeable", b, r) for b in initial.block_poses.keys() for r in tamp_problem.regions
         if (r in P.ENVIRONMENT_NAMES) or ((b in tamp_problem.goal_cooked) and (r in P.STOVE_NAMES))]
    for b, p in initial.block_poses.items():
        init += [("Block", b), ("Pose", b, p), ("AtPose", b, p)]
    goal_literals = [("Cooked", b) for b in tamp_problem.goal_cooked]
    for b, r in tamp_problem.goal_regions.items():
        if isinstance(r, np.ndarray):
            init += [("Pose", b, r)]
            goal_literals += [("AtPose", b, r)]
        else:
            blocks = [b] if isinstance(b, str) else b
            regions = [r] if isinstance(r, str) else r
            conditions = []
            for body, region in product(blocks, regions):
                init += [("Region", region), ("Placeable", body, region)]
                conditions += [("In", body, region)]
            goal_literals.append(ps.Or(*conditions))
    for r, q in initial.robot_confs.items():
        init += [("Robot", r), ("CanMove", r), ("Conf", q), ("AtConf", r, q), ("HandEmpty", r)]
        if tamp_problem.goal_conf is not None:
            goal_literals += [("AtConf", r, q)]
    here = Path(P.__file__).parent
    stream_map = {
        "s-grasp": ps.from_fn(lambda b: ps.Output(P.GRASP)),
        "s-region": ps.from_gen_fn(P.get_pose_gen(tamp_problem.regions)),
        "s-ik": ps.from_fn(P.inverse_kin_fn),
        "s-motion": ps.from_fn(P.plan_motion),
        "t-region": ps.from_test(P.get_region_test(tamp_problem.regions)),
        "t-cfree": ps.from_test(lambda *args: not P.collision_test(*args)),
        "dist": P.distance_fn,
        "duration": P.duration_fn,
    }
    return ps.PDDLProblem((here / "domain.pddl").read_text(), {}, [(here / "stream.pddl").read_text()],
                          stream_map, init, ps.And(*goal_literals))


def replay_ok(P, tamp_problem, plan) -> bool:
    """PDDLStream's apply_action through the plan, then the goal: regions, home conf."""
    import copy

    import numpy as np

    state = copy.deepcopy(tamp_problem.initial)
    for action in plan:
        for state in P.apply_action(state, action):
            pass
    for b, r in tamp_problem.goal_regions.items():
        if b not in state.block_poses or not P.interval_contains(
                tamp_problem.regions[r], P.get_block_interval(b, state.block_poses[b])):
            return False
    return all(np.allclose(state.robot_confs[r], q) for r, q in tamp_problem.initial.robot_confs.items())


def one(tree: str, problem: str, seed: int, max_time: float) -> dict:
    sys.path.insert(0, tree)
    from examples.continuous_tamp import primitives as P

    from treetamp import pddlstream as ps

    tp = getattr(P, problem)()
    t = time.perf_counter()
    plan, cost, _ = ps.solve(build(P, tp, ps), max_time=max_time, seed=seed)
    dt = time.perf_counter() - t
    return {"problem": problem, "seed": seed, "solved": plan is not None, "seconds": round(dt, 4),
            "length": len(plan) if plan else None, "cost": cost if plan else None,
            "replayed": bool(plan) and replay_ok(P, tp, plan)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pddlstream", required=True, help="a PDDLStream tree (../shared/peer builds one)")
    ap.add_argument("--problems", nargs="+", default=["tight", "blocked"])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--max-time", type=float, default=30.0)
    ap.add_argument("--warm", action="store_true", help="all seeds in this process")
    ap.add_argument("--cold", action="store_true", help="an empty K* cache for every seed")
    ap.add_argument("--one", nargs=2, metavar=("PROBLEM", "SEED"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.pddlstream, args.one[0], int(args.one[1]), args.max_time)))
        return 0
    for problem in args.problems:
        rows = []
        for seed in range(args.seeds):
            if args.warm:
                rows.append(one(args.pddlstream, problem, seed, args.max_time))
            else:
                import os
                import tempfile

                env = dict(os.environ)
                with tempfile.TemporaryDirectory() as cache:
                    if args.cold:
                        env["XDG_CACHE_HOME"] = cache
                    out = subprocess.run([sys.executable, __file__, "--pddlstream", args.pddlstream,
                                          "--max-time", str(args.max_time), "--one", problem, str(seed)],
                                         capture_output=True, text=True, check=True, env=env)
                rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(json.dumps(rows[-1]), flush=True)
        ok = [r for r in rows if r["solved"] and r["replayed"]]
        times = [r["seconds"] for r in rows]
        print(f"{problem}: {len(ok)}/{len(rows)} solved and replayed | solve() median "
              f"{statistics.median(times):.3f} s (min {min(times):.3f}, max {max(times):.3f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
