"""Base and arm motion costs, old code beside new, interleaved (issue 14 items 1 and 2).

    .venv/bin/python benchmarks/bench_motion.py --old /work/baseline/src [--scenes 4] [--seed 7]

Two worker processes run the streams, one per source tree (PYTHONPATH set to --old and
to this checkout's src); the parent sends them the same queries one by one, alternating
which goes first, so machine load hits both alike. Printed: medians per family, old and
new side by side.

- base: plan-free-motion between two free bases on opposite sides of the (first) table,
  random yaws; the whole stream call, the final simulator check included. Each new path is
  replayed by world/validate's own densify-and-check (margin 0) and counted if it hits.
- arm: for each grasp direction a base from sample-base-position with IK there, then
  plan-arm-motion from the tucked arm; how often the straight line to the pre-grasp fails
  and a via posture or RRT-Connect is needed, the cost of each, and failures.
- "old algorithm, new checker": the old stream code's planning (straight, else RRT-Connect
  + shortcut) run in the new worker, to tell the planner's gain from the collision
  checker's (world/collision.py changed beside this work).
- ompl (new worker, when `ompl` imports): OMPL's SE(2) RRT-Connect + path simplification
  with the same exact footprint check per state (world/planar.footprint_hits), then the same
  final simulator check, on the same base queries.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
FAMILIES = ("open", "blocked", "cluttered")


# ---------------------------------------------------------------- worker side
def _queries(family: str, n_scenes: int, seed: int, per_scene: int):
    """Base query pairs: deterministic, the same in both workers (same generator code)."""
    import numpy as np
    from treetamp.world.generate import generate_scenes
    from treetamp.world.sim import World
    out = []
    for si, spec in enumerate(generate_scenes(family, n_scenes, seed)):
        w = World(spec)
        rng = np.random.default_rng([seed, si])
        t = spec.tables[0]
        hx, hy = t.size[0] / 2, t.size[1] / 2
        got, tries = 0, 0
        while got < per_scene and tries < 200:
            tries += 1
            axis = int(rng.integers(2))
            h, o = (hx, hy) if axis == 0 else (hy, hx)
            ends = []
            for sign in (-1, 1):
                d, off = rng.uniform(0.27, 0.7), rng.uniform(-0.8, 0.8) * o
                c = (t.center[0] + sign * (h + d), t.center[1] + off) if axis == 0 else \
                    (t.center[0] + off, t.center[1] + sign * (h + d))
                ends.append((round(c[0], 4), round(c[1], 4), round(float(rng.uniform(-math.pi, math.pi)), 4)))
            if any(w.collision.base_check(e) for e in ends):
                continue
            out.append((si, ends[0], ends[1]))
            got += 1
        w.close()
    return out


def _ompl_plan(world, a, b, free, rng_seed: int):
    """OMPL SE(2) RRT-Connect + simplification, exact footprint validity, then the final
    simulator check at the replay's resolution. Returns (ok, length)."""
    import numpy as np
    from ompl import base as ob, geometric as og, util as ou
    from treetamp.streams.pick import PickStreams
    from treetamp.world.motion import BASE_RES, base_diff as _base_diff
    from treetamp.world import floor as F, planar as P
    from treetamp.world.motion import edge_free
    from treetamp.world.types import BaseConf, base_distance
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(rng_seed + 1)
    rects, foot = P.uncovered(F.floor_rects(world)), F.robot_footprint(world, world.arm)
    lo, hi = PickStreams(world)._scene_bounds(BaseConf(*a), BaseConf(*b))    # the RRT's own box
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    for k in range(2):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    # OMPL's own edge resolution (1 % of the space's extent): the final check at the
    # replay's resolution decides anyway.
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: bool(P.footprint_hits(
        np.array([[s.getX(), s.getY(), s.getYaw()]]), rects, foot)[0] < 0))
    st, gl = space.allocState(), space.allocState()
    for s, q in ((st, a), (gl, b)):
        s.setX(q[0]); s.setY(q[1]); s.setYaw(q[2])
    ss.setStartAndGoalStates(st, gl)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    if not ss.solve(1.0) or not ss.haveExactSolutionPath():
        return False, 0.0, ss.getLastPlanComputationTime() * 1e3, 0.0
    ss.simplifySolution()
    path = [np.array([s.getX(), s.getY(), s.getYaw()]) for s in ss.getSolutionPath().getStates()]
    ok = all(edge_free(u, v, free, _base_diff, BASE_RES) for u, v in zip(path, path[1:]))
    confs = [BaseConf(*map(float, q)) for q in path]
    return (ok, sum(base_distance(u, v) for u, v in zip(confs, confs[1:])),    # as BaseTraj.length
            ss.getLastPlanComputationTime() * 1e3, ss.getLastSimplificationTime() * 1e3)


def _old_arm_ms(streams, q, conf, rng) -> float:
    """The old plan-arm-motion (straight, else RRT-Connect + shortcut) on this tree's checker."""
    import numpy as np
    from treetamp.streams.pick import ARM_RES
    from treetamp.world import robot as R
    from treetamp.world.motion import edge_free, plain_diff, rrt_connect, shortcut
    w, base = streams.world, q.as_tuple()
    start, pre = np.array(w.arm), np.array(conf.pregrasp)
    lo, hi = np.array(w.model.lower), np.array(w.model.upper)
    free = lambda c: w.collision.check(base, tuple(c), fingers=R.FINGER_OPEN) is None   # noqa: E731
    t0 = time.perf_counter()
    free(start)
    if not edge_free(start, pre, free, plain_diff, ARM_RES):
        path = rrt_connect(start, pre, lambda: rng.uniform(lo, hi), free, plain_diff, ARM_RES,
                           step_size=6.0, rng=rng, max_iterations=300)
        if path is not None:
            shortcut(path, free, plain_diff, ARM_RES, rng)
    ms = (time.perf_counter() - t0) * 1e3
    w.sync()
    return ms


def worker(args) -> None:
    import numpy as np
    import treetamp.world  # noqa: F401  (pybullet without its banner)
    from treetamp.streams.pick import DIRECTIONS, PickStreams
    try:                      # a tree from before issue 19: the streams' own failure type
        from treetamp.world.types import StreamFailure as Failed
    except ImportError:
        from treetamp.engine.kinds import Failed
    from treetamp.world.generate import generate_scenes
    from treetamp.world.sim import World
    from treetamp.world.types import BaseConf
    from treetamp.world import robot as R
    from treetamp.world.motion import edge_free, interpolate, rrt_connect, shortcut
    try:
        from treetamp.world.motion import BASE_RES, base_diff as _base_diff
    except ImportError:       # a tree from before issue 19: the validator's own copy
        from treetamp.world.validate import BASE_RES, _base_diff
    try:
        from treetamp.world.floor import plan_base_path
    except ImportError:          # the old tree has no planar planner
        plan_base_path = None
    worlds: dict[tuple[str, int], tuple] = {}

    def world(family: str, si: int):
        if (family, si) not in worlds:
            spec = generate_scenes(family, args.scenes, args.seed)[si]
            w = World(spec)
            worlds[(family, si)] = (w, PickStreams(w), World(spec))
        return worlds[(family, si)]

    for line in sys.stdin:
        job = json.loads(line)
        fam, si = job["family"], job["scene"]
        w, s, replay = world(fam, si)
        rng = np.random.default_rng(job["seed"])
        res: dict = {}
        if job["kind"] == "base":
            a, b = BaseConf(*job["a"]), BaseConf(*job["b"])
            t0 = time.perf_counter()
            r = s.plan_free_motion(a, b, rng)
            res["ms"] = (time.perf_counter() - t0) * 1e3
            res["ok"] = not isinstance(r, Failed)
            if res["ok"]:
                res["length"] = r.length
                res["waypoints"] = len(r.waypoints)
                pts = [np.array(c.as_tuple()) for c in r.waypoints]
                bad = 0
                for u, v in zip(pts, pts[1:]):       # the replay's own points, real contact only
                    for q in [u] + interpolate(u, v, _base_diff, BASE_RES):
                        bad += replay.collision.check(tuple(q), replay.arm, self_check=False) is not None
                res["replay_hits"] = bad
            if res["ok"] and plan_base_path is not None:     # untimed: did the plane answer?
                free = lambda c: w.collision.check(tuple(c), w.arm, self_check=False) is None   # noqa: E731
                res["planar"] = plan_base_path(w, np.array(a.as_tuple()), np.array(b.as_tuple()), w.arm, free,
                                               _base_diff, BASE_RES) is not None
                w.sync()
        elif job["kind"] == "rrt":
            # The old stream's algorithm (straight line, else RRT-Connect + shortcut) on this
            # tree's collision checker: what the planner alone gains.
            a, b = BaseConf(*job["a"]), BaseConf(*job["b"])
            free = lambda c: w.collision.check(tuple(c), w.arm, self_check=False) is None   # noqa: E731
            qa, qb = np.array(a.as_tuple()), np.array(b.as_tuple())
            t0 = time.perf_counter()
            ok = all(free(np.array(q.as_tuple())) for q in (a, b))
            if ok and not edge_free(qa, qb, free, _base_diff, BASE_RES):
                lo, hi = s._scene_bounds(a, b)
                path = rrt_connect(qa, qb, lambda: rng.uniform(lo, hi), free, _base_diff, BASE_RES,
                                   step_size=10.0, rng=rng, max_iterations=600)
                ok = path is not None and bool(shortcut(path, free, _base_diff, BASE_RES, rng))
            res = {"ms": (time.perf_counter() - t0) * 1e3, "ok": ok}
            w.sync()
        elif job["kind"] == "ompl":
            free = lambda c: w.collision.check(tuple(c), w.arm, self_check=False) is None   # noqa: E731
            t0 = time.perf_counter()
            ok, length, solve_ms, simplify_ms = _ompl_plan(w, job["a"], job["b"], free, job["seed"])
            res = {"ms": (time.perf_counter() - t0) * 1e3, "ok": ok, "length": length,
                   "solve_ms": solve_ms, "simplify_ms": simplify_ms}
            w.sync()
        else:                                           # arm
            target = w.spec.target
            d = DIRECTIONS[job["direction"]]
            g = s.grasp(target, d)
            res = {"ik": False}
            if not isinstance(g, Failed):
                for _ in range(12):
                    q = s.base_position(target, g, rng.uniform(0, 1, 3))
                    if isinstance(q, Failed):
                        continue
                    conf = s.inverse_kinematics(target, g, q, rng)
                    if isinstance(conf, Failed):
                        continue
                    t0 = time.perf_counter()
                    r = s.plan_arm_motion(q, conf, rng)
                    ok = not isinstance(r, Failed)
                    mid = r.path[1] if ok and len(r.path) == 4 else None
                    via = mid is not None and (mid == tuple(R.READY) or (mid[1], mid[3]) == (-0.3, -2.0))
                    res = {"ik": True, "ms": (time.perf_counter() - t0) * 1e3, "ok": ok,
                           "via": via, "rrt": not ok or (len(r.path) > 3 and not via)}
                    if plan_base_path is not None:            # new tree: the old algorithm too
                        res["old_alg_ms"] = _old_arm_ms(s, q, conf, np.random.default_rng(job["seed"]))
                    break
        print(json.dumps(res), flush=True)


# ---------------------------------------------------------------- parent side
class Worker:
    def __init__(self, src: str, args) -> None:
        env = dict(os.environ, PYTHONPATH=src, OPENBLAS_NUM_THREADS="1")
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--scenes", str(args.scenes),
               "--seed", str(args.seed)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, text=True)

    def ask(self, job: dict) -> dict:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _med(xs) -> str:
    return f"{statistics.median(xs):8.2f}" if xs else "     n/a"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", default="", help="src/ of the old code (e.g. /work/baseline/src)")
    ap.add_argument("--new", default=str(HERE.parent / "src"))
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--per-scene", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-ompl", action="store_true")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    if not args.old:
        ap.error("--old SRC is required")
    sys.path.insert(0, args.new)
    import treetamp.world  # noqa: F401
    old, new = Worker(args.old, args), Worker(args.new, args)
    try:
        import ompl  # noqa: F401
        with_ompl = not args.no_ompl
    except ImportError:
        with_ompl = False
    print(f"{'':24s}{'old ms':>9s}{'new ms':>9s}   (medians; same queries, interleaved)")
    for fam in FAMILIES:
        qs = _queries(fam, args.scenes, args.seed, args.per_scene)
        res: dict[str, list] = {"old": [], "new": [], "ompl": [], "rrt": []}
        for k, (si, a, b) in enumerate(qs):
            job = {"kind": "base", "family": fam, "scene": si, "a": a, "b": b, "seed": k}
            order = (("old", old), ("new", new)) if k % 2 == 0 else (("new", new), ("old", old))
            for name, wk in order:
                res[name].append(wk.ask(job))
            res["rrt"].append(new.ask(dict(job, kind="rrt")))
            if with_ompl:
                res["ompl"].append(new.ask(dict(job, kind="ompl")))
        o, n = res["old"], res["new"]
        print(f"base {fam:10s} n={len(qs):3d}   {_med([r['ms'] for r in o])} {_med([r['ms'] for r in n])}"
              f"   failures old {sum(not r['ok'] for r in o)} new {sum(not r['ok'] for r in n)}; "
              f"length old {_med([r['length'] for r in o if r['ok']])} new {_med([r['length'] for r in n if r['ok']])} m;"
              f" new paths hitting on replay {sum(r.get('replay_hits', 0) > 0 for r in n)},"
              f" answered by the plane {sum(r.get('planar', False) for r in n)}")
        print(f"  old algorithm, new checker {_med([r['ms'] for r in res['rrt']])} ms"
              f"   failures {sum(not r['ok'] for r in res['rrt'])}")
        if with_ompl:
            m = res["ompl"]
            print(f"  ompl RRTConnect+simplify   {_med([r['ms'] for r in m])} ms   (solve {_med([r['solve_ms'] for r in m])},"
                  f" simplify {_med([r['simplify_ms'] for r in m])}) failures {sum(not r['ok'] for r in m)}"
                  f" ({sum(not r['ok'] and r['simplify_ms'] == 0 for r in m)} unsolved in 1 s, the rest hit"
                  f" in the final check);"
                  f" length {_med([r['length'] for r in m if r['ok']])} m")
        arm: dict[str, list] = {"old": [], "new": []}
        for si in range(args.scenes):
            for di in range(5):
                job = {"kind": "arm", "family": fam, "scene": si, "direction": di, "seed": 100 + 5 * si + di}
                order = (("old", old), ("new", new)) if di % 2 == 0 else (("new", new), ("old", old))
                for name, wk in order:
                    arm[name].append(wk.ask(job))
        for name in ("old", "new"):
            rs = [r for r in arm[name] if r["ik"]]
            st = [r["ms"] for r in rs if not r["rrt"] and not r.get("via")]
            vi = [r["ms"] for r in rs if r.get("via")]
            rr = [r["ms"] for r in rs if r["rrt"]]
            print(f"arm  {fam:10s} {name}: {len(rs):3d} motions, straight {len(st):3d}, via posture {len(vi):3d}, "
                  f"RRT {len(rr):3d} ({100 * len(rr) / max(1, len(rs)):.0f} %), failed {sum(not r['ok'] for r in rs)}; "
                  f"median all {_med([r['ms'] for r in rs])}  straight {_med(st)}  via {_med(vi)}  RRT {_med(rr)} ms")
            if name == "new" and rs and "old_alg_ms" in rs[0]:
                print(f"  old arm algorithm, new checker, same queries: median {_med([r['old_alg_ms'] for r in rs])} ms")
    old.close()
    new.close()


if __name__ == "__main__":
    main()
