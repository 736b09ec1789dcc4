"""Learned against random on the search issue's scenes, side by side, in one run.

Run: .venv/bin/python benchmarks/bench_heuristics.py [--families open blocked] [--count 20]
     [--seed 0] [--time-limit 60] [--json FILE]
     .venv/bin/python benchmarks/bench_heuristics.py --timing     # features / decision costs

Scenes: generate_scenes(family, count, seed), solve seed = scene index, both policies on the
same scene one after the other. Prints per family the success rates, median times and the
median of the per-scene time ratio learned/random (and the ratio of the medians).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time


def timing() -> None:
    import numpy as np

    from treetamp.heuristics.features import SceneRenderer
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.search.interfaces import Decision
    from treetamp.skeleton.types import StreamStep
    from treetamp.streams.pick import DIRECTIONS, PickStreams
    from treetamp.world.generate import generate_scenes
    from treetamp.world.sim import World

    for fam in ("open", "cluttered"):
        spec = generate_scenes(fam, 1, 0)[0]
        r = SceneRenderer(spec)
        r.height_maps("box0")
        t0 = time.perf_counter()
        for _ in range(50):
            r.height_maps("box0")
        print(f"{fam}: two height maps (48x48 fine + coarse) {1000 * (time.perf_counter() - t0) / 50:.2f} ms")
        r.close()
        with World(spec) as w:
            s = PickStreams(w)
            pol = LearnedPolicy(w, s)
            t0 = time.perf_counter()
            pol.view("box0")
            print(f"{fam}: first direction decision (render, reach and approach features, ring grid and "
                  f"its base-network summary, hand probes, CNN) {1000 * (time.perf_counter() - t0):.2f} ms")
            dec = Decision("discrete", tuple(DIRECTIONS))
            step = _step("sample-grasp-direction", ("box0",), ("#d0",))
            rng = np.random.default_rng(0)
            t0 = time.perf_counter()
            for _ in range(200):
                pol.propose(step, dec, {}, [], rng)
            print(f"{fam}: cached direction decision {1000 * (time.perf_counter() - t0) / 200:.3f} ms")
            g = next(x for x in (s.grasp("box0", d) for d in DIRECTIONS) if hasattr(x, "direction"))
            bstep = _step("sample-base-position", ("box0", "p-box0", "#d0", "#g0"), ("#q0",))
            bdec = Decision("continuous", dim=3)
            t0 = time.perf_counter()
            pol.propose(bstep, bdec, {"#g0": g}, [], rng)
            t1 = time.perf_counter()
            tried = []
            for _ in range(10):
                tried.append(pol.propose(bstep, bdec, {"#g0": g}, tried, rng))
            t2 = time.perf_counter()
            print(f"{fam}: first base decision (128 candidates scored) {1000 * (t1 - t0):.2f} ms, "
                  f"next ones {1000 * (t2 - t1) / 10:.3f} ms")
            pol.close()


def _step(stream, inputs, outputs):
    from treetamp.skeleton.types import StreamStep

    return StreamStep(stream, tuple(inputs), tuple(outputs))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--families", nargs="*", default=["open", "blocked"])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--timing", action="store_true")
    args = ap.parse_args()
    if args.timing:
        timing()
        return
    from treetamp.planner import solve
    from treetamp.world.generate import generate_scenes

    rows = []
    for fam in args.families:
        for i, spec in enumerate(generate_scenes(fam, args.count, args.seed)):
            row = {"family": fam, "scene": spec.name}
            for pol in ("random", "learned"):
                r = solve(spec, policy=pol, seed=i, time_limit=args.time_limit)
                row[pol] = {"solved": r.solved, "validated": r.validated, "time": r.time_s["total"],
                            "iterations": r.stats["iterations"], "ik_calls": r.stats["ik_calls"]}
            rows.append(row)
            print(f"{spec.name}: random {row['random']['time']:.2f} s ({row['random']['solved']}), "
                  f"learned {row['learned']['time']:.2f} s ({row['learned']['solved']})", flush=True)
    summary = {}
    for fam in args.families:
        rs = [r for r in rows if r["family"] == fam]
        tr = [r["random"]["time"] for r in rs]
        tl = [r["learned"]["time"] for r in rs]
        ratios = [b / a for a, b in zip(tr, tl) if a > 0]
        summary[fam] = {
            "scenes": len(rs),
            "success_random": sum(r["random"]["solved"] for r in rs) / len(rs),
            "success_learned": sum(r["learned"]["solved"] for r in rs) / len(rs),
            "median_time_random": statistics.median(tr), "median_time_learned": statistics.median(tl),
            "ratio_of_medians": statistics.median(tl) / statistics.median(tr),
            "median_per_scene_ratio": statistics.median(ratios),
            "median_ik_random": statistics.median(r["random"]["ik_calls"] for r in rs),
            "median_ik_learned": statistics.median(r["learned"]["ik_calls"] for r in rs)}
        s = summary[fam]
        print(f"{fam:10s} success random {100 * s['success_random']:.0f} % learned {100 * s['success_learned']:.0f} %, "
              f"median time random {s['median_time_random']:.2f} s learned {s['median_time_learned']:.2f} s, "
              f"ratio of medians {s['ratio_of_medians']:.2f}, median per-scene ratio {s['median_per_scene_ratio']:.2f}, "
              f"median IK calls {s['median_ik_random']} vs {s['median_ik_learned']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"args": vars(args), "summary": summary, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
