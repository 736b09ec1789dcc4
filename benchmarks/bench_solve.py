"""Random-policy solve on generated scenes: success rate and median time per family.

Run: .venv/bin/python benchmarks/bench_solve.py [--count 20] [--seed 0] [--time-limit 60]
(`treetamp bench` is the full protocol with resumable results; this is the quick check.)
"""
from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter

from treetamp.planner import solve
from treetamp.world.generate import FAMILIES, generate_scenes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--policy", default="random")
    ap.add_argument("--families", nargs="*", default=list(FAMILIES))
    args = ap.parse_args()
    for fam in args.families:
        times, solved, validated, stops = [], 0, 0, Counter()
        t0 = time.perf_counter()
        for i, spec in enumerate(generate_scenes(fam, args.count, args.seed)):
            r = solve(spec, policy=args.policy, seed=i, time_limit=args.time_limit)
            times.append(r.time_s["total"])
            solved += r.solved
            validated += r.validated
            stops[r.stop_reason] += 1
        print(f"{fam:12s} solved {solved}/{args.count} ({100 * solved / args.count:.0f} %), "
              f"validated {validated}, median {statistics.median(times):.2f} s, "
              f"max {max(times):.2f} s, stops {dict(stops)}, wall {time.perf_counter() - t0:.0f} s",
              flush=True)


if __name__ == "__main__":
    main()
