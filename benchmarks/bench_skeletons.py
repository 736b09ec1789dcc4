"""Parse time of the pick domain + stream files, and skeleton generation with k = 50.

Run: .venv/bin/python benchmarks/bench_skeletons.py [--repeats N] [--cache]
Prints medians; the planner (in-process translator, search process) is included in the
skeleton figure. The same problem is asked every repeat, so by default plancache is off
(TREETAMP_NO_CACHE=1) and every repeat runs K*; --cache shows what repeats cost with it on.
See benchmarks/bench_kstar.py for per-solve figures against the old code.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from treetamp.lang.pddl import parse_domain, parse_problem
from treetamp.lang.streams import parse_streams
from treetamp.skeleton.generate import generate_skeletons

DATA = Path(__file__).parents[1] / "src" / "treetamp" / "data"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("-k", type=int, default=50)
    ap.add_argument("--cache", action="store_true", help="leave plancache on")
    args = ap.parse_args()
    if not args.cache:
        os.environ["TREETAMP_NO_CACHE"] = "1"
    texts = {n: (DATA / f"pick_{n}.pddl").read_text() for n in ("domain", "stream", "problem")}
    parse = []
    for _ in range(max(args.repeats, 50)):
        t = time.perf_counter()
        d = parse_domain(texts["domain"], "domain")
        s = parse_streams(texts["stream"], "stream", d)
        parse.append(time.perf_counter() - t)
    p = parse_problem(texts["problem"], d, "problem", s)
    gen, count = [], 0
    for _ in range(args.repeats):
        t = time.perf_counter()
        report = generate_skeletons(d, s, p, k=args.k)
        gen.append(time.perf_counter() - t)
        count = len(report.skeletons)
    print(f"parse domain+stream: median {statistics.median(parse) * 1e3:.2f} ms "
          f"(max {max(parse) * 1e3:.2f} ms, n={len(parse)})")
    print(f"skeletons k={args.k}: median {statistics.median(gen):.3f} s (min {min(gen):.3f}, "
          f"max {max(gen):.3f}, n={len(gen)}); {count} distinct skeletons, "
          f"{report.planner_calls} planner calls, {report.plans_seen} plans in the last call; "
          f"plancache {'on' if args.cache else 'off'}")


if __name__ == "__main__":
    main()
