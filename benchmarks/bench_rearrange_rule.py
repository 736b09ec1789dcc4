"""The failure-guided skeleton rule against plain widening, on the same rearrange trials.

    .venv/bin/python benchmarks/bench_rearrange_rule.py [--family rearrange] [--count 20]
        [--seed 0] [--repeats 2] [--policy learned] [--time-limit 60] [--json FILE]

guided: a failure that names a box in the way (the hand's probe, IK, a motion) blames it;
skeletons that move blamed boxes open first, targeted K* questions ask for "GOAL and not
(AtPose box p-box)", and the set-aside tier opens only once something is blamed.
plain: the paper's skeleton widening alone (a new branch when the root's visits exceed
6 n^2), the set-aside tier opened as soon as the pick-only one is exhausted.
Trials alternate between the two in one process, so the machine's load hits both alike.
Prints success, median and p90 time, median skeletons opened and K* calls, and the ratio.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys


def _p(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--family", default="rearrange")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--policy", default="learned")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)

    from treetamp.bench.trials import warm_up
    from treetamp.planner import solve
    from treetamp.search.config import SearchConfig
    from treetamp.world.generate import generate_scenes

    warm_up()
    specs = generate_scenes(a.family, a.count, a.seed)
    modes = {"guided": SearchConfig(failure_guided=True), "plain": SearchConfig(failure_guided=False)}
    rows = []
    for spec in specs:
        for rep in range(a.repeats):
            order = list(modes) if (len(rows) // 2) % 2 == 0 else list(reversed(modes))
            for mode in order:
                r = solve(spec, policy=a.policy, seed=rep, time_limit=a.time_limit, config=modes[mode])
                rows.append({"scene": spec.name, "seed": rep, "mode": mode, "solved": r.solved,
                             "validated": r.validated, "time": r.time_s["total"],
                             "opened": r.stats["skeletons_opened"], "kstar": r.stats["planner_calls"],
                             "iterations": r.stats["iterations"]})
                print(json.dumps(rows[-1]), file=sys.stderr)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    print(f"{a.family}, {len(specs)} scenes x {a.repeats} seeds, policy {a.policy}, "
          f"budget {a.time_limit:.0f} s")
    print("| rule | solved+validated | median time [s] | p90 [s] | median skeletons opened | "
          "mean opened | median K* calls |")
    print("|---|---|---|---|---|---|---|")
    med = {}
    for mode in modes:
        rs = [r for r in rows if r["mode"] == mode]
        times = [r["time"] if r["solved"] else a.time_limit for r in rs]
        med[mode] = statistics.median(times)
        ok = sum(r["solved"] and r["validated"] for r in rs)
        print(f"| {mode} | {ok}/{len(rs)} | {med[mode]:.3f} | {_p(times, 0.9):.3f} | "
              f"{statistics.median(r['opened'] for r in rs):.0f} | "
              f"{statistics.mean(r['opened'] for r in rs):.1f} | "
              f"{statistics.median(r['kstar'] for r in rs):.0f} |")
    pairs = {}
    for r in rows:
        pairs.setdefault((r["scene"], r["seed"]), {})[r["mode"]] = r
    ratios = [p["guided"]["time"] / p["plain"]["time"] for p in pairs.values() if len(p) == 2]
    print(f"guided/plain time, median of {len(ratios)} paired trials: {statistics.median(ratios):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
