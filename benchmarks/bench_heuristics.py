"""Learned against random on the search issue's scenes, side by side, in one run.

Run: .venv/bin/python benchmarks/bench_heuristics.py [--families open blocked] [--count 20]
     [--seed 0] [--time-limit 60] [--json FILE]
     .venv/bin/python benchmarks/bench_heuristics.py --timing     # features / decision costs
     .venv/bin/python benchmarks/bench_heuristics.py --first --old /work/baseline/src [--count 5]
         # the first decision per target, its parts, this checkout against an older one

--first: two worker processes, this checkout and (with --old) the code under that src
folder, are handed the same generated scenes (every family) one after the other, so both see
the same machine load; each times LearnedPolicy.view on box0 in a fresh policy (the real
first decision) and then its parts one by one, and returns every box's direction
probabilities and base rankings, which are compared: the printed medians sit side by side.

Scenes: generate_scenes(family, count, seed), solve seed = scene index, both policies on the
same scene one after the other. Prints per family the success rates, median times and the
median of the per-scene time ratio learned/random (and the ratio of the medians).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

FAMILIES = ("open", "blocked", "cluttered", "unreachable")
PARTS = ("total", "renderer", "render", "reach", "grid", "summary", "hand", "cnn")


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


def _parts(spec, w, s, pol) -> dict:
    """Seconds of each part of a first decision on box0, as the code at hand does it."""
    import numpy as np

    from treetamp.heuristics import features as F
    from treetamp.heuristics import reach as RC
    try:                      # a tree from before issue 19: the streams' own failure type
        from treetamp.world.types import StreamFailure as Failed
    except ImportError:
        from treetamp.engine.kinds import Failed

    t: dict[str, float] = {}
    obj, m = "box0", pol.models
    t0 = time.perf_counter()
    if hasattr(F, "shared_renderer"):             # this checkout: the process's renderer, reloaded
        r = F.shared_renderer()
        r.reload(spec)
    else:                                         # before: a new client per policy
        r = F.SceneRenderer(spec)
    t1 = time.perf_counter()
    img = r.height_maps(obj)
    t2 = time.perf_counter()
    t["renderer"], t["render"] = t1 - t0, t2 - t1
    if not hasattr(F, "shared_renderer"):
        r.close()
    try:
        from treetamp.heuristics import oneview
    except ImportError:
        oneview = None
    if oneview is not None:                       # one pass: reported under "reach", grid 0
        oneview.grasp_geometry.cache_clear()      # a new scene's box sizes are new
        t0 = time.perf_counter()
        reach, grid = oneview.view_geometry(spec, obj, RC.surroundings(spec, obj), full=False)
        t["reach"], t["grid"] = time.perf_counter() - t0, 0.0
    else:
        t0 = time.perf_counter()
        reach = RC.target_reach_features(spec, obj)
        t1 = time.perf_counter()
        grid = RC.ring_grid(spec, obj)
        t["reach"], t["grid"] = t1 - t0, time.perf_counter() - t1
    t0 = time.perf_counter()
    summary = m.summary(grid[None], reach[None])
    t1 = time.perf_counter()
    hand = np.array([[not isinstance(s.grasp(obj, d), Failed) for d in _dirs()]])
    t2 = time.perf_counter()
    sc = F.target_scalars(w.sizes[obj], spec.bottom(spec.box(obj)))
    m.direction_probs(img[None], sc[None], reach[None], summary, hand)
    t["summary"], t["hand"], t["cnn"] = t1 - t0, t2 - t1, time.perf_counter() - t2
    return t


def _dirs():
    from treetamp.world.types import DIRECTIONS

    return DIRECTIONS


def first_worker() -> None:
    """Reads `family seed index` lines, answers one JSON line each (see --first)."""
    import numpy as np

    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.pick import PickStreams
    from treetamp.world.generate import generate_scenes
    from treetamp.world.sim import World

    for line in sys.stdin:
        fam, seed, i = line.split()
        spec = generate_scenes(fam, int(i) + 1, int(seed))[int(i)]
        with World(spec) as w:
            s = PickStreams(w)
            pol = LearnedPolicy(w, s)
            t0 = time.perf_counter()
            pol.view("box0")
            total = time.perf_counter() - t0
            parts = _parts(spec, w, s, pol)
            parts["total"] = total
            probs, ranks = {}, {}
            for b in spec.boxes:
                probs[b.name] = [float(x) for x in pol.view(b.name)[2]]
                for d in _dirs():
                    g = s.grasp(b.name, d)
                    if hasattr(g, "direction"):
                        ranked = pol.rank_bases(b.name, g, np.random.default_rng(7))
                        ranks[f"{b.name} {d}"] = np.asarray(ranked).round(12).tolist()
            pol.close()
        print(json.dumps({"scene": spec.name, "t": parts, "probs": probs, "ranks": ranks}), flush=True)


def first(args) -> None:
    here = os.path.abspath(__file__)
    src = os.path.join(os.path.dirname(os.path.dirname(here)), "src")
    sides = {"new": src} | ({"old": args.old} if args.old else {})
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    procs = {k: subprocess.Popen([sys.executable, here, "--first-worker"], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, text=True, env=dict(env, PYTHONPATH=v))
             for k, v in sides.items()}

    def ask(k, msg):
        procs[k].stdin.write(msg + "\n")
        procs[k].stdin.flush()
        return json.loads(procs[k].stdout.readline())

    cold = {k: 1000 * ask(k, f"open {args.seed + 99} 0")["t"]["total"] for k in procs}   # first in the process
    times = {k: {f: {p: [] for p in PARTS} for f in args.families} for k in procs}
    worst, rank_diff, n_probs, n_ranks = 0.0, 0, 0, 0
    for fam in args.families:
        for i in range(args.count):
            got = {}
            for k in (list(procs) if i % 2 == 0 else list(procs)[::-1]):    # alternate who goes first
                got[k] = ask(k, f"{fam} {args.seed} {i}")
                for p in PARTS:
                    times[k][fam][p].append(1000 * got[k]["t"][p])
            if "old" in got:
                a, b = got["old"], got["new"]
                for box, pa in a["probs"].items():
                    worst = max(worst, max(abs(x - y) for x, y in zip(pa, b["probs"][box])))
                    n_probs += 1
                rank_diff += sum(a["ranks"][key] != b["ranks"].get(key) for key in a["ranks"])
                rank_diff += len(set(b["ranks"]) - set(a["ranks"]))
                n_ranks += len(a["ranks"])
    for p in procs.values():
        p.stdin.close()
        p.wait()
    print(f"first decision on box0, median ms over {args.count} scenes per family (seed {args.seed}); "
          f"'reach' of the new code is reach + approach + ring grid in one pass")
    print(f"{'family':12s} {'part':9s} " + " ".join(f"{k:>8s}" for k in procs))
    for fam in args.families:
        for p in PARTS:
            print(f"{fam:12s} {p:9s} " + " ".join(f"{statistics.median(times[k][fam][p]):8.2f}" for k in procs))
    print("first view in a fresh process (its first pybullet client, lazy imports; scene open-"
          f"{args.seed + 99}-0): " + ", ".join(f"{k} {v:.2f} ms" for k, v in cold.items()))
    allt = {k: [x for f in args.families for x in times[k][f]["total"]] for k in procs}
    print("all families total: " + ", ".join(f"{k} {statistics.median(v):.2f} ms" for k, v in allt.items()))
    if "old" in procs:
        print(f"exactness: {n_probs} targets, max |direction probability old - new| = {worst:.3g}; "
              f"{n_ranks} base rankings (128 candidates, rng seed 7), {rank_diff} differ")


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
    ap.add_argument("--first", action="store_true", help="first-decision cost per part (module docstring)")
    ap.add_argument("--old", default=None, help="with --first: an older checkout's src folder to compare")
    ap.add_argument("--first-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.first_worker:
        first_worker()
        return
    if args.first:
        args.families = list(FAMILIES) if args.families == ["open", "blocked"] else args.families
        args.count = 5 if args.count == 20 else args.count
        first(args)
        return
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
