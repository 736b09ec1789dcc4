"""How wide each feasible direction is, and where a model's errors fall by that width.

    .venv/bin/python benchmarks/label_measure.py --scenes data/heldout_C data/heldout_D \
        --families distractors kitchen [--seeds 1000] [--models DIR] [--json FILE]

A direction label is 1 when *some* base gives a grasp, however few do. For every 1 label of
the given families this draws `--seeds` uniform ring seeds (sample-base-position's own
[0,1]^3, a generator per label), and counts the free bases and the IK successes (one IK call
per free base): the label's **measure**, the fraction of seeds that give a grasp at once.
Then the model's (default: the shipped) direction errors at threshold 0.5, the positives and
false negatives by measure band, and the accuracy when positives narrower than a width
counted as undecided (left out). A measure of 0 for a 1 label: its grasp was found by a
larger search than this one. Resumable: rows already in --json are kept.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

BANDS = (0.0, 0.002, 0.005, 0.01, 0.03, 0.1, 1.01)
WIDTHS = (0.002, 0.005, 0.01)


def measure(world, streams, obj: str, d: int, rng, seeds: int) -> tuple[int, int]:
    from treetamp.engine.kinds import Failed
    from treetamp.world.types import DIRECTIONS

    g = streams.grasp(obj, DIRECTIONS[d])
    free = ok = 0
    for v in rng.random((seeds, 3)):
        res = streams.base_position(obj, g, tuple(float(x) for x in v))
        if isinstance(res, Failed):
            continue
        free += 1
        ok += not isinstance(streams.inverse_kinematics(obj, g, res, rng), Failed)
    return free, ok


def measure_set(folder: str, families, seeds: int, done: dict, out) -> None:
    from treetamp.heuristics.datagen import shard_files, shard_spec
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    tag = Path(folder).name
    for f in shard_files(folder):
        with np.load(f) as z:
            fam, y, targets = str(z["family"]), z["direction"], [str(t) for t in z["targets"]]
            scene = str(z["scene"])
            ids = {k: z[k] for k in ("family", "scene_seed", "scene_index", "scene")}
        todo = [(int(t), int(d)) for t, d in zip(*np.nonzero(y == 1)) if f"{tag}:{scene}:{t}:{d}" not in done]
        if fam not in families or not todo:
            continue
        world = World(shard_spec(ids))
        try:
            streams = PickStreams(world)
            for t, d in todo:
                key = f"{tag}:{scene}:{t}:{d}"   # t: the target's row in its shard
                rng = np.random.default_rng(int(hashlib.sha256(key.encode()).hexdigest()[:12], 16))
                t0 = time.perf_counter()
                free, ok = measure(world, streams, targets[t], d, rng, seeds)
                done[key] = row = {"key": key, "family": fam, "free": free, "ik": ok, "seeds": seeds,
                                   "s": round(time.perf_counter() - t0, 2)}
                if out is not None:
                    out.write(json.dumps(row) + "\n")
                    out.flush()
        finally:
            world.close()


def report(folders, families, done: dict, models_dir) -> None:
    from treetamp.heuristics.datagen import load_dataset
    from treetamp.heuristics.evaluate import predict
    from treetamp.heuristics.nn import Models

    models = Models.load(models_dir)
    rows = []                                   # (family, label, probability, measure or None)
    for folder in folders:
        data = load_dataset(folder, grids=True)
        p, _ = predict(models, data)
        tag, scenes = Path(folder).name, data["target_scene"]
        first = {}
        for t, sc in enumerate(scenes):
            first.setdefault(str(sc), t)
        for t in range(len(data["direction"])):
            fam = str(data["target_family"][t])
            if fam not in families:
                continue
            for d in range(5):
                y = int(data["direction"][t, d])
                key = f"{tag}:{scenes[t]}:{t - first[str(scenes[t])]}:{d}"
                m = done.get(key)
                rows.append((fam, y, float(p[t, d]), m["ik"] / m["seeds"] if m else None))
    for fam in families:
        r = [x for x in rows if x[0] == fam]
        err = [x for x in r if (x[2] >= 0.5) != (x[1] == 1)]
        pos = [x for x in r if x[1] == 1 and x[3] is not None]
        print(f"{fam}: {len(r)} labels, {sum(x[1] for x in r)} positive, {len(err)} errors "
              f"({sum(x[1] == 0 for x in err)} false positives), accuracy {1 - len(err) / max(len(r), 1):.4f}")
        for lo, hi in zip(BANDS, BANDS[1:]):
            band = [x for x in pos if lo <= x[3] < hi]
            print(f"   measure [{lo:.3f}, {min(hi, 1):.3f}): {len(band):4d} positives, "
                  f"{sum(x[2] < 0.5 for x in band)} false negatives")
        for w in WIDTHS:
            kept = [x for x in r if x[1] == 0 or x[3] is None or x[3] >= w]
            e = sum((x[2] >= 0.5) != (x[1] == 1) for x in kept)
            print(f"   positives narrower than {w} left out ({len(r) - len(kept)}): accuracy {1 - e / len(kept):.4f} "
                  f"({e} errors of {len(kept)})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="+", required=True, help="dataset folders (treetamp datagen)")
    ap.add_argument("--families", nargs="+", required=True)
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--models", default=None, help="model folder (default: the shipped one)")
    ap.add_argument("--json", default=None, help="JSON-lines file of every measured label (resumes)")
    args = ap.parse_args(argv)
    done: dict = {}
    if args.json and Path(args.json).exists():
        for line in Path(args.json).read_text().splitlines():
            row = json.loads(line)
            done[row["key"]] = row
    out = open(args.json, "a") if args.json else None
    try:
        for folder in args.scenes:
            measure_set(folder, set(args.families), args.seeds, done, out)
    finally:
        if out is not None:
            out.close()
    report(args.scenes, args.families, done, args.models)
    return 0


if __name__ == "__main__":
    sys.exit(main())
