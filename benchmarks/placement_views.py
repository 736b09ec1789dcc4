"""How well the direction network foresees a placement: the measurement behind lookahead.py.

    .venv/bin/python benchmarks/placement_views.py --scenes bench/standard/scenes/sorting20 \
        --count 10 --models src/treetamp/data/models data/models [--search-models DIR] [--no-look-ahead]

Solves each scene (trial seed = its index, as `treetamp bench` does) with the learned policy
on `--search-models` (default: the shipped ones). Every time the search ranks bases for setting
a box down, the box is stood at that placement in the scene as it stands, every model of
`--models` gives its direction probability for the grasp the box is held with (the hand probed
there), and the simulator says whether any of the search's 8 best bases has an IK solution
(base-position stream, then IK, one generator seed). Prints per model the AUROC and accuracy
(threshold 0.5) of those probabilities against that outcome, and the outcomes by grasp (top or
side). `--json FILE` keeps every row.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

TOP_BASES = 8


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", required=True, help="folder of scenario files")
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--models", nargs="+", required=True, help="model folders to score")
    ap.add_argument("--search-models", default=None, help="model folder the search runs on")
    ap.add_argument("--no-look-ahead", action="store_true", help="the search without lookahead.py")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import treetamp.heuristics.policy as P
    from treetamp.engine.kinds import Failed
    from treetamp.heuristics.metrics import auroc
    from treetamp.heuristics.placement_room import hand_hits
    from treetamp.streams import grasps as G
    from treetamp.heuristics.nn import Models
    from treetamp.planner import solve
    from treetamp.world.types import DIRECTIONS

    scored = {m: Models.load(m) for m in args.models}
    if args.search_models is not None:
        search = Models.load(args.search_models)
        P.default_models = lambda folder=None: search
    if args.no_look_ahead:
        P.LearnedPolicy._placing_odds = lambda self, obj: {}
    rows: list[dict] = []
    rank = P.LearnedPolicy.rank_bases

    def watched(self, obj, grasp, rng, place=None):
        ranked = rank(self, obj, grasp, rng, place)
        if place is None:
            return ranked
        ok = 0
        for seed in ranked[:TOP_BASES]:
            q = self.streams.base_position(obj, grasp, seed, place)
            if not isinstance(q, Failed) and not isinstance(
                    self.streams.inverse_kinematics(obj, grasp, q, np.random.default_rng(0), place), Failed):
                ok = 1
                break
        # the hand probe at the placement (the box is in the hand now: the grasp from its
        # shape, sample-grasp's first finger axis)
        size = self.world.sizes[obj]
        hand = [not G.infeasible_reason(d, size) and not hand_hits(self.streams, obj, G.make_grasp(obj, d, size, 0), place)
                for d in DIRECTIONS]
        keep, di, row = self.models, DIRECTIONS.index(grasp.direction), {"obj": obj, "ok": ok}
        row["top"] = grasp.direction == DIRECTIONS[0]
        key = (self.scene(place)[0], obj)
        for name, m in scored.items():
            self.models = m
            self._views.pop(key, None)            # views are cached per scene, not per model
            row[name] = float(self.view(obj, place, hand)[2][di])
        self._views.pop(key, None)
        self.models = keep
        rows.append(row)
        return ranked

    P.LearnedPolicy.rank_bases = watched
    files = sorted(Path(args.scenes).glob("*.yaml"))[:args.count]
    for i, f in enumerate(files):
        n = len(rows)
        r = solve(str(f), seed=i, time_limit=90, validate=False)
        print(f"{f.stem}: solved {r.solved}, {r.stats['iterations']} iterations, {len(rows) - n} placements",
              flush=True)
    y = np.array([r["ok"] for r in rows])
    top = np.array([r["top"] for r in rows], dtype=bool)
    print(f"{len(rows)} placements, {int(y.sum())} with IK among the {TOP_BASES} best bases; "
          f"top grasps {int(top.sum())} ({int((~y[top].astype(bool)).sum())} without), "
          f"side grasps {int((~top).sum())} ({int((~y[~top].astype(bool)).sum())} without)")
    for name in args.models:
        p = np.array([r[name] for r in rows])
        a = auroc(y, p)
        print(f"{name}: AUROC {'-' if a is None else f'{a:.3f}'}, accuracy {((p >= 0.5) == y).mean():.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
