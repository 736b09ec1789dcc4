"""Single-character corruptions of valid K* cache entries never change an answer (issue 21).

Run: .venv/bin/python benchmarks/bench_cache_corruption.py [--trials 60] [--case scene]
        [--scene blocked-demo] [--seed 21] [--where all|plans]

A cold solve (empty cache dir) fills the disk cache; each trial then changes one character
of one entry so that the file stays valid JSON with its key intact, clears the in-memory
cache (a fresh process), solves again and compares the answer with the cold one. Counted:
tracebacks, answers that differ, entries left corrupted (not rewritten). Works on any
revision of the code (point PYTHONPATH at another src to measure it).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import sys
import tempfile
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALPHABET = "0123456789abcdefxyz.-+eE,:[]{}\" tn"


def corrupt_once(path: Path, rng: random.Random, where: str = "all") -> str:
    """`where="plans"`: only inside the stored plans (most of an entry is K*'s log)."""
    text, key = path.read_text(), path.stem
    lo, hi = 0, len(text)
    if where == "plans":
        lo = text.index('"plans": ') + len('"plans": ')
        hi = text.index('"exhausted"', lo)
    while True:
        i = rng.randrange(lo, hi)
        new = text[:i] + rng.choice(ALPHABET) + text[i + 1:]
        if new == text or key not in new:
            continue
        try:
            json.loads(new)
        except ValueError:
            continue
        path.write_text(new)
        return new


def plain(x):
    import numpy as np

    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (tuple, list)):
        return [plain(v) for v in x]
    if isinstance(x, dict):
        return [plain(kv) for kv in sorted(x.items(), key=lambda kv: repr(kv[0]))]
    if hasattr(x, "__dict__"):
        return [type(x).__name__, plain(sorted(vars(x).items()))]
    return x


def solver(case: str, scene: str):
    if case == "scene":
        from treetamp.planner import solve

        def run():
            r = solve(scene, policy="learned", seed=0, time_limit=30)
            return r.solved, r.validated, r.stop_reason, r.plan
        return run
    from treetamp.engine import solve
    sys.path.insert(0, str(ROOT / "examples"))
    import blocks2d

    def run():
        sol = solve(blocks2d.problem(case, 0)[0], seed=0, time_limit=30)
        return sol.solved, sol.stop_reason, plain([(a.name, a.args) for a in sol.plan or ()])
    return run


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--case", default="scene", help="'scene' or a blocks2d problem (blocked, tight)")
    ap.add_argument("--scene", default="blocked-demo")
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--where", choices=("all", "plans"), default="all",
                    help="change any character, or only one inside the stored plans")
    args = ap.parse_args()
    home = tempfile.mkdtemp(prefix="treetamp-corrupt-")
    os.environ["XDG_CACHE_HOME"] = home
    os.environ.pop("TREETAMP_NO_CACHE", None)
    from treetamp.skeleton import plancache

    run = solver(args.case, args.scene)
    cold = run()
    files = sorted((Path(home) / "treetamp" / "kstar").glob("*.json"))
    originals = {f: f.read_text() for f in files}
    rng = random.Random(args.seed)
    tracebacks = differ = kept = 0
    for trial in range(args.trials):
        f = rng.choice(files)
        bad = corrupt_once(f, rng, args.where)
        plancache.clear_memory()
        try:
            got = run()
        except Exception:  # noqa: BLE001 - counting them is the point
            tracebacks += 1
            print(f"trial {trial}: {traceback.format_exc().splitlines()[-1]}")
            got = None
        if got is not None and got != cold:
            differ += 1
            print(f"trial {trial}: answer differs (solved {got[0]}, {got[-2 if args.case == 'scene' else 1]})")
        if f.read_text() == bad:
            kept += 1
        f.write_text(originals[f])      # every trial corrupts a valid entry
    shutil.rmtree(home, ignore_errors=True)
    print(f"{args.case} {args.scene if args.case == 'scene' else ''} ({args.where}): cold solved={cold[0]}, "
          f"{len(files)} entries, {args.trials} corruptions: {tracebacks} tracebacks, "
          f"{differ} answers differ, {kept} entries left corrupted")


if __name__ == "__main__":
    main()
