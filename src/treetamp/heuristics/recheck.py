"""`treetamp datagen --recheck-zeros MODELS --out DIR`: more labelling where a 0 label is doubtful.
`treetamp datagen --search-zeros SEEDS --out DIR`: more labelling on every 0 label.

A positive label is certain (a grasp was found); a 0 only says that the sweeps found none. A
trained model points at the zeros worth a second look and, through its base network, at the
base poses to try: any grasp found there flips the label, and is right whatever proposed it.
But the zeros a model doubts are not the only wrong ones: a held-out set scored after only
its doubted zeros were searched favours the models that did the doubting. The model-free
search gives every zero the same, larger search, so a held-out set's errors count the same
for every model.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from treetamp.heuristics import datagen as D
from treetamp.heuristics import labels as L

PROPOSALS = 20      # ring-grid cells per doubted 0 label that recheck_zeros tries IK from


def recheck_zeros(path, models_dir=None, threshold: float = 0.3, workers: int = 2, quiet: bool = False,
                  proposals: int = PROPOSALS) -> dict:
    """Spend more labelling where a 0 label is doubtful: every 0 label (reason base or IK) that
    the given models score above `threshold` gets the full dense sweep (all of DENSE_SWEEP,
    DENSE_IK_TRIES calls per base; once per label), and IK from the `proposals` cells of its
    ring grid the base network scores best (once per label), in place. The cheap training
    sweep misses ~2 % of the feasible directions (held-out scenes, full vs 192 x 1 sweep: 6 of
    290 labels), and even the full sweep misses small feasible patches between its cells;
    those are the zeros a model doubts. Recorded in each shard ("rechecked",
    "proposals_checked") and in the manifest."""
    from treetamp.heuristics import reach as RC
    from treetamp.heuristics.evaluate import predict
    from treetamp.heuristics.nn import Models
    from treetamp.world.types import DIRECTIONS

    path = Path(path)
    models = Models.load(models_dir)
    files = D.shard_files(path)
    D.add_reach(files)
    specs = D.specs_of(files)
    manifest = json.loads((path / "manifest.json").read_text()) if (path / "manifest.json").exists() else {}
    jobs = []
    n_checked = 0
    for f in files:
        with np.load(f) as z:
            data = {k: z[k] for k in ("images", "scalars", "reach", "reason", "base_target", "base_direction",
                                      "base_candidate", "targets")}
            direction, reason = z["direction"], z["reason"]
            # Shards labelled with the full sweep already (held-out sets: the default) skip it.
            nb = int(z["dense_bases"]) if "dense_bases" in z.files else int(manifest.get("dense_sweep_bases", 0))
            nt = int(z["dense_ik_tries"]) if "dense_ik_tries" in z.files else int(manifest.get("dense_ik_tries", 0))
            n_dense = 0 if nb >= len(L.DENSE_SWEEP) and nt >= L.DENSE_IK_TRIES else len(L.DENSE_SWEEP)
            # a pair is done once both searches ran on it (without proposals: the dense sweep)
            key = "proposals_checked" if proposals > 0 else "rechecked"
            done = {(int(t), int(d)) for t, d in z[key]} if key in z.files else set()
        data["grid"] = D.grids_job((specs[str(f)], [str(t) for t in data["targets"]]))
        pd, _ = predict(models, data)
        only = {(int(t), int(d)) for t, d in zip(*np.nonzero((direction == 0) & (pd > threshold)
                                                            & np.isin(reason, [3, 4])))} - done
        if not only:
            continue
        props = {}
        if proposals > 0:
            scores = models.grid_probs(data["grid"], data["reach"])
            for t, d in only:
                best = [i for i in np.argsort(-scores[t, d], kind="stable")[:proposals] if scores[t, d, i] > 0]
                if best:
                    props[(t, d)] = RC.grid_poses(specs[str(f)], str(data["targets"][t]), DIRECTIONS[d])[best]
        jobs.append((str(f), str(f), n_dense, L.DENSE_IK_TRIES, only, props))
        n_checked += len(only)
    t0 = time.perf_counter()
    _, flipped = D.run_relabel_jobs(jobs, workers, "rechecking zeros", quiet)
    manifest.setdefault("rechecks", []).append({"models": str(models_dir), "threshold": threshold, "scenes": len(jobs),
                                         "zeros_checked": n_checked, "flipped_to_1": flipped,
                                         "proposals": proposals,
                                         "dense_sweep_bases": len(L.DENSE_SWEEP), "dense_ik_tries": L.DENSE_IK_TRIES,
                                         "elapsed_s": round(time.perf_counter() - t0, 1)})
    (path / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest["rechecks"][-1]


def search_zeros(path, seeds: int = L.SEARCH_SEEDS, ik_tries: int = L.SEARCH_IK_TRIES, workers: int = 2,
                 quiet: bool = False, families=None) -> dict:
    """Every 0 label (reason base or IK) of the dataset that no search has seen yet gets
    labels.search_feasible (`seeds` uniform ring seeds, `ik_tries` IK calls per free base),
    in place; no model chooses which. `families`: only their scenes, family by family in
    that order (the search is long; the families that matter most can go first). Recorded in
    each shard ("searched") and the manifest."""
    path = Path(path)
    files = D.shard_files(path)
    if families is not None:
        fam = {}
        for f in files:
            with np.load(f) as z:
                fam[f] = str(z["family"])
        files = sorted((f for f in files if fam[f] in families), key=lambda f: list(families).index(fam[f]))
    manifest = json.loads((path / "manifest.json").read_text()) if (path / "manifest.json").exists() else {}
    jobs = [(str(f), seeds, ik_tries) for f in files]
    t0 = time.perf_counter()
    n_checked, flipped = D.run_relabel_jobs(jobs, workers, "searching zeros", quiet, job=_search_job)
    manifest.setdefault("searches", []).append({"seeds": seeds, "ik_tries": ik_tries, "scenes": len(jobs),
                                                "families": list(families) if families is not None else "all",
                                                "zeros_checked": n_checked, "flipped_to_1": flipped,
                                                "elapsed_s": round(time.perf_counter() - t0, 1)})
    (path / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest["searches"][-1]


def _search_job(args) -> tuple[str, int, int, float]:
    """search_zeros on one shard: (shard, seeds, ik_tries) -> (scene, zeros searched, flipped, s)."""
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World
    from treetamp.world.types import DIRECTIONS

    src, seeds, ik_tries = args
    t0 = time.perf_counter()
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    direction, reason = arrays["direction"].copy(), arrays["reason"].copy()
    searched = {(int(t), int(d)) for t, d in arrays.get("searched", np.zeros((0, 2), int))}
    todo = [(int(t), int(d)) for t, d in zip(*np.nonzero((direction == 0) & np.isin(reason, [3, 4])))
            if (int(t), int(d)) not in searched]
    scene = str(arrays["scene"])
    if not todo:
        return scene, 0, 0, time.perf_counter() - t0
    flipped = 0
    world = World(D.shard_spec(arrays))
    try:
        streams = PickStreams(world)
        for t, d in todo:
            obj = str(arrays["targets"][t])
            rng = L.label_rng(scene, obj, d, int(arrays["label_seed"]), "|search")
            ok, _ = L.search_feasible(world, streams, obj, DIRECTIONS[d], rng, seeds, ik_tries)
            if ok:
                direction[t, d], reason[t, d] = 1, L.REASONS.index("ok")
                flipped += 1
    finally:
        world.close()
    arrays.update(direction=direction, reason=reason,
                  searched=np.array(sorted(searched | set(todo)), dtype=np.int16).reshape(-1, 2))
    D.write_shard(src, arrays)
    return scene, len(todo), flipped, time.perf_counter() - t0
