"""Old code against this checkout on the same trials, interleaved, medians per part.

    git worktree add /tmp/treetamp-old 8f7aad8      # the code to compare against
    .venv/bin/python benchmarks/compare_solve.py --old /tmp/treetamp-old/src \
        [--families open blocked cluttered unreachable] [--count 20] [--seed 0] [--repeats 1]
    .venv/bin/python benchmarks/compare_solve.py --old /tmp/treetamp-old/src \
        --scenes bench/standard/scenes/sorting20 [--count 10]    # scene folders instead

Each side runs in its own long-lived process, as a bench worker does: the old one calls
`planner.solve` per trial (what its bench did), this checkout solves in a `Session` (what
its bench does now; `--fresh`: a `planner.solve` per trial too). Trials alternate between
the two sides, first one then the other, so a change in the machine's load (it swings ~3x
here) hits both alike. Scenes are written
to files once, so both sides load the same bytes. Each side keeps its own K* answer cache
(a fresh folder), so neither reuses what the other planned. Prints, per family and policy, the
median of each part of `time_s` and the new/old ratio; `--json FILE` keeps every row.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

PARTS = ("total", "load", "skeleton", "search")


def worker(side: str, fresh: bool = False) -> None:
    """Read trials as JSON lines on stdin, answer one JSON line each on stdout."""
    out = os.fdopen(os.dup(1), "w")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)                # PyBullet and K* print on the C-level stdout
    os.dup2(devnull, 2)
    from treetamp.bench.trials import warm_up

    warm_up()
    if side == "new" and not fresh:
        from treetamp.session import Session

        solve = Session().solve
    else:
        from treetamp.planner import solve
    for line in sys.stdin:
        t = json.loads(line)
        r = solve(t["path"], policy=t["policy"], seed=t["seed"], time_limit=t["time_limit"])
        out.write(json.dumps({"solved": r.solved, "validated": r.validated, "time_s": r.time_s,
                              "iterations": r.stats.get("iterations", 0), "plan": r.plan}) + "\n")
        out.flush()


def _spawn(side: str, src: str | None, cache: Path, fresh: bool = False) -> subprocess.Popen:
    env = dict(os.environ)
    env["XDG_CACHE_HOME"] = str(cache / side)
    if src:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, __file__, "--worker", side] + (["--fresh"] if fresh else [])
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)


def _ask(proc: subprocess.Popen, trial: dict) -> dict:
    proc.stdin.write(json.dumps(trial) + "\n")
    proc.stdin.flush()
    line = proc.stdout.readline()
    if not line:
        raise RuntimeError(f"worker died (exit {proc.wait()})")
    return json.loads(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", required=False, help="src/ folder of the code to compare against")
    ap.add_argument("--families", nargs="*", default=["open", "blocked", "cluttered", "unreachable"])
    ap.add_argument("--scenes", nargs="*", metavar="DIR",
                    help="scene folders (their first --count .yaml files each) instead of --families")
    ap.add_argument("--policies", default="learned,random")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--fresh", action="store_true",
                    help="this checkout too calls planner.solve per trial (no session): a fresh solve")
    ap.add_argument("--worker", choices=["old", "new"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args.worker, args.fresh)
    if not args.old:
        ap.error("--old SRC is required")
    from treetamp.world.generate import generate_scenes
    from treetamp.world.scenario import scene_to_yaml

    tmp = Path(tempfile.mkdtemp(prefix="treetamp-compare-"))
    trials = []
    scenes: list[tuple[str, str, Path]] = []        # (family, scene name, file)
    if args.scenes:
        args.families = []
        for d in args.scenes:
            fam = Path(d).name
            args.families.append(fam)
            scenes += [(fam, f.stem, f) for f in sorted(Path(d).glob("*.yaml"))[:args.count]]
    else:
        for fam in args.families:
            for spec in generate_scenes(fam, args.count, args.seed):
                path = tmp / f"{spec.name}.yaml"
                path.write_text(scene_to_yaml(spec))
                scenes.append((fam, spec.name, path))
    index: dict[str, int] = {}
    for fam, name, path in scenes:
        i = index[fam] = index.get(fam, -1) + 1
        for rep in range(args.repeats):
            for pol in args.policies.split(","):      # both policies: the same seed
                trials.append({"family": fam, "scene": name, "path": str(path), "policy": pol,
                               "repeat": rep, "seed": 1000 * rep + i, "time_limit": args.time_limit})
    sides = {"old": _spawn("old", args.old, tmp), "new": _spawn("new", None, tmp, args.fresh)}
    rows = []
    try:
        for i, t in enumerate(trials):
            order = ("old", "new") if i % 2 == 0 else ("new", "old")
            for side in order:
                r = _ask(sides[side], t)
                rows.append({**t, "side": side, **r})
            if (i + 1) % 20 == 0:
                print(f"  {i + 1}/{len(trials)} trials", file=sys.stderr, flush=True)
    finally:
        for proc in sides.values():
            proc.stdin.close()
            proc.wait(10)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    _table(rows, args, "all trials")
    _same_plans(rows)
    if args.repeats > 1:
        # A session reuses what is a function of the scene alone (K* answers, the learned
        # policy's views): the first visit of each scene shows the cost without that reuse.
        _table([r for r in rows if r["repeat"] == 0], args, "first repeat only")


def _same_plans(rows: list[dict]) -> None:
    """How many trials got the same plan (every action and bound value) on both sides."""
    by = {}
    for r in rows:
        by.setdefault((r["scene"], r["policy"], r["repeat"]), {})[r["side"]] = r
    pairs = [v for v in by.values() if len(v) == 2]
    differ = [k for k, v in by.items() if len(v) == 2 and v["old"].get("plan") != v["new"].get("plan")]
    print(f"\nsame plan on both sides: {len(pairs) - len(differ)}/{len(pairs)} trials")
    for k in differ[:20]:
        print(f"  differs: {k[0]} {k[1]} repeat {k[2]}")


def _table(rows: list[dict], args, title: str) -> None:
    print(f"\n{title}\n{'family':12s} {'policy':8s} {'side':4s} {'solved':>7s} " +
          " ".join(f"{p:>9s}" for p in PARTS) + "   (medians, s)")
    for fam in args.families:
        for pol in args.policies.split(","):
            med = {}
            for side in ("old", "new"):
                sel = [r for r in rows if r["family"] == fam and r["policy"] == pol and r["side"] == side]
                if not sel:
                    continue
                med[side] = {p: statistics.median(r["time_s"][p] for r in sel) for p in PARTS}
                solved = sum(r["solved"] for r in sel)
                print(f"{fam:12s} {pol:8s} {side:4s} {solved:3d}/{len(sel):<3d} " +
                      " ".join(f"{med[side][p]:9.4f}" for p in PARTS))
            if len(med) == 2:
                print(f"{'':12s} {'':8s} {'new/old':>12s} " +
                      " ".join(f"{med['new'][p] / max(med['old'][p], 1e-9):9.2f}" for p in PARTS))


if __name__ == "__main__":
    main()
