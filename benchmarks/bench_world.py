"""World-layer figures (not a timed test): prints medians.

    .venv/bin/python benchmarks/bench_world.py [--n 300]

Aims (issue 3): scene load < 50 ms; IK on reachable poses >= 99 % solved with position
error < 5 mm and orientation error < 2 deg, median < 2 ms per solved call; one
collision check < 0.2 ms.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from treetamp.streams.pick import DIRECTIONS, PickStreams, StreamFailure
from treetamp.world import robot as R
from treetamp.world.kinematics import rotation_error
from treetamp.world.scenario import builtin_names, load_scenario
from treetamp.world.sim import World


def ms(xs) -> str:
    return f"{statistics.median(xs) * 1e3:.3f} ms"


def bench_load(reps: int) -> None:
    for name in builtin_names():
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            w = World(load_scenario(name))
            times.append(time.perf_counter() - t)
            w.close()
        print(f"scene load {name:18s} median {ms(times)}  (max {max(times) * 1e3:.1f} ms)")


def bench_ik(n: int) -> None:
    w = World(load_scenario("open-demo"))
    rng, pose_rng = np.random.default_rng(1), np.random.default_rng(2)
    solved, times, perr, rerr = 0, [], [], []
    for _ in range(n):
        q = pose_rng.uniform(w.model.lower, w.model.upper)   # a pose the arm reaches
        target, _, _ = w.chain.fk(q)
        t = time.perf_counter()
        res = w.ik.solve(target, rng, first=[R.READY], restarts=40)
        dt = time.perf_counter() - t
        if res is None:
            continue
        w.set_robot((0.0, 0.0, 0.0), res.q)
        sim = w.tcp_pose_sim()       # verified with pybullet's own FK
        perr.append(float(np.linalg.norm(sim[:3, 3] - target[:3, 3])))
        rerr.append(float(np.linalg.norm(rotation_error(target[:3, :3], sim[:3, :3]))))
        solved += 1
        times.append(dt)
    print(f"IK on {n} reachable poses (random joint values): solved {100 * solved / n:.1f} %, "
          f"median {ms(times)} per solved call, max pos err {max(perr) * 1000:.2f} mm, "
          f"max rot err {math.degrees(max(rerr)):.3f} deg, mean descents {w.ik.solves / n:.2f}")
    # The IK stream on real grasps: verified pose, limits, collisions, pre-grasp, approach.
    ps = PickStreams(w)
    times, ok, calls = [], 0, 0
    for d in DIRECTIONS:
        g = ps.grasp("box1", d)
        if isinstance(g, StreamFailure):
            continue
        for _ in range(n // 5):
            q = ps.base_position("box1", g, rng.uniform(0, 1, 3))
            if isinstance(q, StreamFailure):
                continue
            t = time.perf_counter()
            a = ps.inverse_kinematics("box1", g, q, rng)
            dt = time.perf_counter() - t
            calls += 1
            if not isinstance(a, StreamFailure):
                ok += 1
                times.append(dt)
    print(f"IK stream on open-demo grasps from sampled bases: {ok}/{calls} succeed, "
          f"median {ms(times)} per successful call (collision-checked grasp + pre-grasp + approach)")
    w.close()


def bench_collision(n: int) -> None:
    w = World(load_scenario("cluttered-demo"))
    rng = np.random.default_rng(4)
    cc = w.collision
    base = (-0.2, -0.95, math.pi / 2)
    full, world_only, bases = [], [], []
    for _ in range(n):
        q = tuple(rng.uniform(w.model.lower, w.model.upper))
        t = time.perf_counter()
        cc.check(base, q)
        full.append(time.perf_counter() - t)
        t = time.perf_counter()
        cc.check(base, q, self_check=False)
        world_only.append(time.perf_counter() - t)
        b = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3))
        t = time.perf_counter()
        cc.base_check(b)
        bases.append(time.perf_counter() - t)
    print(f"collision check, robot conf vs cluttered-demo (+ self): median {ms(full)}; "
          f"without self-collision {ms(world_only)}; base pose (arm tucked) {ms(bases)}")
    t = time.perf_counter()
    for _ in range(n):
        w.restore(w.save())
    print(f"save + restore: {(time.perf_counter() - t) / n * 1e6:.1f} us")
    w.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--loads", type=int, default=15)
    args = ap.parse_args()
    bench_load(args.loads)
    bench_ik(args.n)
    bench_collision(args.n)


if __name__ == "__main__":
    main()
