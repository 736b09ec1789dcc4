"""World-layer figures (not a timed test): prints medians.

    .venv/bin/python benchmarks/bench_world.py [--n 300]
    .venv/bin/python benchmarks/bench_world.py --old /work/baseline/src   # collision, old vs new

Aims (issue 3): scene load < 50 ms; IK on reachable poses >= 99 % solved with position
error < 5 mm and orientation error < 2 deg, median < 2 ms per solved call; one
collision check < 0.2 ms.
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

import numpy as np

from treetamp.streams.pick import DIRECTIONS, Failed, PickStreams
from treetamp.world import robot as R
from treetamp.world.kinematics import quat_matrix, rotation_error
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
        if isinstance(g, Failed):
            continue
        for _ in range(n // 5):
            q = ps.base_position("box1", g, rng.uniform(0, 1, 3))
            if isinstance(q, Failed):
                continue
            t = time.perf_counter()
            a = ps.inverse_kinematics("box1", g, q, rng)
            dt = time.perf_counter() - t
            calls += 1
            if not isinstance(a, Failed):
                ok += 1
                times.append(dt)
    print(f"IK stream on open-demo grasps from sampled bases: {ok}/{calls} succeed, "
          f"median {ms(times)} per successful call (collision-checked grasp + pre-grasp + approach)")
    w.close()


CHECKS = ("check+self", "check", "base_check", "gripper_check")


def collision_cases(w: World, n: int, seed: int = 4) -> dict[str, list]:
    """The same configurations in every process: arm confs from one base by the table, bases
    anywhere, free-hand poses round the boxes (random orientation)."""
    rng = np.random.default_rng(seed)
    arms = [tuple(float(v) for v in rng.uniform(w.model.lower, w.model.upper)) for _ in range(n)]
    bases = [tuple(float(v) for v in (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3)))
             for _ in range(n)]
    boxes = sorted(w.movable())
    tcps = []
    for _ in range(n):
        centre = w.object_matrix(boxes[rng.integers(len(boxes))])[:3, 3]
        q = rng.normal(size=4)
        t = np.eye(4)
        t[:3, :3] = quat_matrix(q / np.linalg.norm(q))
        t[:3, 3] = centre + rng.uniform(-0.15, 0.15, 3)
        tcps.append(t)
    return {"check+self": arms, "check": arms, "base_check": bases, "gripper_check": tcps}


ARM_BASE = (-0.2, -0.95, math.pi / 2)      # by cluttered-demo's table, the arm over it


def time_checks(w: World, kind: str, cases: list) -> tuple[list[float], list[str | None]]:
    """Seconds per call and the verdicts; one pass, so each call moves from the last conf."""
    cc, times, verdicts = w.collision, [], []
    call = {"check+self": lambda c: cc.check(ARM_BASE, c),
            "check": lambda c: cc.check(ARM_BASE, c, self_check=False),
            "base_check": cc.base_check,
            "gripper_check": cc.gripper_check}[kind]
    for c in cases:
        t = time.perf_counter()
        v = call(c)
        times.append(time.perf_counter() - t)
        verdicts.append(v)
    w.sync()
    return times, verdicts


def collision_worker(scene: str, n: int) -> None:
    """Answer 'KIND' lines on stdin with one JSON line: the times and verdicts of a pass."""
    w = World(load_scenario(scene))
    cases = collision_cases(w, n)
    print("ready", flush=True)
    for line in sys.stdin:
        times, verdicts = time_checks(w, line.strip(), cases[line.strip()])
        print(json.dumps({"times": times, "verdicts": verdicts}), flush=True)


class _Worker:
    def __init__(self, src: str, scene: str, n: int) -> None:
        env = dict(os.environ, PYTHONPATH=src)
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker", "--scene", scene, "--n", str(n)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        assert self.proc.stdout.readline().strip() == "ready"

    def run(self, kind: str) -> dict:
        self.proc.stdin.write(kind + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _body(verdict: str | None) -> str | None:
    return None if verdict is None else verdict.split(" (")[0]


def bench_collision_vs_old(old_src: str, scene: str, n: int, rounds: int) -> None:
    """Old and new checkers in two processes on the same configurations, passes interleaved
    (old/new order alternating), so machine load hits both alike; medians of all calls."""
    new_src = str(Path(__file__).resolve().parents[1] / "src")
    workers = {"old": _Worker(old_src, scene, n), "new": _Worker(new_src, scene, n)}
    times = {(s, k): [] for s in workers for k in CHECKS}
    differ = {k: 0 for k in CHECKS}
    text_differs = {k: 0 for k in CHECKS}
    hits = {k: 0 for k in CHECKS}
    try:
        for r in range(rounds):
            for kind in CHECKS:
                sides = ("old", "new") if r % 2 == 0 else ("new", "old")
                out = {s: workers[s].run(kind) for s in sides}
                for s in sides:
                    times[s, kind] += out[s]["times"]
                if r == 0:
                    a, b = out["old"]["verdicts"], out["new"]["verdicts"]
                    differ[kind] = sum(_body(x) != _body(y) for x, y in zip(a, b))
                    text_differs[kind] = sum(x != y for x, y in zip(a, b))
                    hits[kind] = sum(x is not None for x in a)
    finally:
        for wk in workers.values():
            wk.close()
    print(f"collision checks on {scene}, {n} configurations x {rounds} interleaved passes "
          f"(old = {old_src}):")
    for kind in CHECKS:
        o, nw = statistics.median(times["old", kind]), statistics.median(times["new", kind])
        print(f"  {kind:14s} old {o * 1e3:.3f} ms  new {nw * 1e3:.3f} ms  ({o / nw:.2f}x)  "
              f"in collision {hits[kind]}/{n}, verdicts naming another body: {differ[kind]} "
              f"(another link: {text_differs[kind] - differ[kind]})")


def bench_collision(n: int, scene: str = "cluttered-demo") -> None:
    w = World(load_scenario(scene))
    cases = collision_cases(w, n)
    med = {k: ms(time_checks(w, k, cases[k])[0]) for k in CHECKS}
    print(f"collision check, robot conf vs {scene} (+ self): median {med['check+self']}; "
          f"without self-collision {med['check']}; base pose (arm tucked) {med['base_check']}; "
          f"free hand {med['gripper_check']}")
    t = time.perf_counter()
    for _ in range(n):
        w.restore(w.save())
    print(f"save + restore: {(time.perf_counter() - t) / n * 1e6:.1f} us")
    w.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--loads", type=int, default=15)
    ap.add_argument("--scene", default="cluttered-demo", help="scene of the collision figures")
    ap.add_argument("--old", metavar="SRC", help="also time the collision checks of another "
                    "checkout's src/ (e.g. /work/baseline/src), interleaved; prints only those")
    ap.add_argument("--rounds", type=int, default=6, help="interleaved passes with --old")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        collision_worker(args.scene, args.n)
    elif args.old:
        bench_collision_vs_old(args.old, args.scene, args.n, args.rounds)
    else:
        bench_load(args.loads)
        bench_ik(args.n)
        bench_collision(args.n, args.scene)


if __name__ == "__main__":
    main()
