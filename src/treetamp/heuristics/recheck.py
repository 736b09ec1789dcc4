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

import functools
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from treetamp.engine.kinds import Failed
from treetamp.heuristics import datagen as D
from treetamp.heuristics import labels as L
from treetamp.progress import ProgressLine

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
    manifest = D.read_manifest(path)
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
        only = {(int(t), int(d)) for t, d in zip(*np.nonzero(L.unproven_zeros(direction, reason)
                                                            & (pd > threshold)))} - done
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
    _, flipped = run_shard_jobs(jobs, workers, "rechecking zeros", quiet)
    return D.record(path, "rechecks", {"models": str(models_dir), "threshold": threshold, "scenes": len(jobs),
                                       "zeros_checked": n_checked, "flipped_to_1": flipped, "proposals": proposals,
                                       "dense_sweep_bases": len(L.DENSE_SWEEP), "dense_ik_tries": L.DENSE_IK_TRIES,
                                       "elapsed_s": round(time.perf_counter() - t0, 1)})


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
    jobs = [(str(f), seeds, ik_tries) for f in files]
    t0 = time.perf_counter()
    n_checked, flipped = run_shard_jobs(jobs, workers, "searching zeros", quiet, job=_search_job)
    return D.record(path, "searches", {"seeds": seeds, "ik_tries": ik_tries, "scenes": len(jobs),
                                       "families": list(families) if families is not None else "all",
                                       "zeros_checked": n_checked, "flipped_to_1": flipped,
                                       "elapsed_s": round(time.perf_counter() - t0, 1)})


def _search_job(args) -> tuple[str, int, int, float]:
    """search_zeros on one shard: (shard, seeds, ik_tries) -> (scene, zeros searched, flipped, s)."""
    from treetamp.world.types import DIRECTIONS

    src, seeds, ik_tries = args

    def feasible(world, streams, arrays, obj, t, d, rng):
        return L.search_feasible(world, streams, obj, DIRECTIONS[d], rng, seeds, ik_tries)[0]

    return _zero_pass(src, "searched", "|search", feasible)


def _zero_pass(src, key: str, tag: str, feasible) -> tuple[str, int, int, float]:
    """One shard's 0 labels (reason base or IK) not yet in its `key` list: each flipped to 1
    where feasible(world, streams, arrays, obj, t, d, rng) finds a grasp (rng: labels.label_rng
    with `tag`), then all of them added to `key`, the shard rewritten whole. -> (scene, zeros,
    flipped, s)."""
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    t0 = time.perf_counter()
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    direction, reason = arrays["direction"].copy(), arrays["reason"].copy()
    seen = {(int(t), int(d)) for t, d in arrays.get(key, np.zeros((0, 2), int))}
    todo = [(int(t), int(d)) for t, d in zip(*np.nonzero(L.unproven_zeros(direction, reason)))
            if (int(t), int(d)) not in seen]
    scene = str(arrays["scene"])
    if not todo:
        return scene, 0, 0, time.perf_counter() - t0
    flipped = 0
    world = World(D.shard_spec(arrays))
    try:
        streams = PickStreams(world)
        for t, d in todo:
            obj = str(arrays["targets"][t])
            rng = L.label_rng(scene, obj, d, int(arrays["label_seed"]), tag)
            if feasible(world, streams, arrays, obj, t, d, rng):
                direction[t, d], reason[t, d] = 1, L.REASONS.index("ok")
                flipped += 1
    finally:
        world.close()
    arrays.update({"direction": direction, "reason": reason,
                   key: np.array(sorted(seen | set(todo)), dtype=np.int16).reshape(-1, 2)})
    D.write_shard(src, arrays)
    return scene, len(todo), flipped, time.perf_counter() - t0


# The base-network-guided search of every 0 label (`datagen --guide-zeros`): of the 41 held-out
# zeros the 3 000-seed search found feasible, the base network's best of 2 000 uniform ring seeds
# gave the grasp for 27, its best 3 for 31: the search finds most of those zeros in a few IK calls,
# cheap enough for the whole training set (~0.1 s a zero), where the model-free one is ~15 s.
GUIDE_SEEDS = 2000
GUIDE_PROPOSALS = 3


def guide_zeros(path, models_dir=None, seeds: int = GUIDE_SEEDS, proposals: int = GUIDE_PROPOSALS,
                ik_tries: int = L.SEARCH_IK_TRIES, workers: int = 2, quiet: bool = False) -> dict:
    """Every 0 label (reason base or IK) of the dataset not yet guided gets IK (`ik_tries` calls)
    from the `proposals` free bases of `seeds` uniform ring seeds that the base network of
    `models_dir` scores best, in place. For training sets: a grasp found is right whatever
    proposed the base, but the zeros it finds are the ones this base network already
    favours, so a held-out set is searched with search_zeros. Recorded in each shard
    ("guided") and the manifest."""
    path = Path(path)
    jobs = [(str(f), str(models_dir) if models_dir is not None else None, seeds, proposals, ik_tries)
            for f in D.shard_files(path)]
    t0 = time.perf_counter()
    n_checked, flipped = run_shard_jobs(jobs, workers, "guiding zeros", quiet, job=_guide_job)
    return D.record(path, "guided", {"models": str(models_dir), "seeds": seeds, "proposals": proposals,
                                     "ik_tries": ik_tries, "scenes": len(jobs),
                                     "zeros_checked": n_checked, "flipped_to_1": flipped,
                                     "elapsed_s": round(time.perf_counter() - t0, 1)})


def guided_feasible(world, streams, spec, obj: str, di: int, base_probs, rng, seeds: int, proposals: int,
                    ik_tries: int) -> bool:
    """Whether IK succeeds from one of the `proposals` best-scored free bases of `seeds` uniform
    ring seeds; base_probs(candidate_features) -> (n,) scores them (the base network)."""
    from treetamp.heuristics import reach as RC
    from treetamp.streams import ring as RG
    from treetamp.world.types import DIRECTIONS

    d = DIRECTIONS[di]
    g = streams.grasp(obj, d)
    if isinstance(g, Failed):
        return False
    ring = streams.ring(obj, g)
    if ring is None:
        return False
    tcp = streams.grasp_matrix(obj, g)[:3, 3]
    s = rng.random((seeds, 3))
    bx, by, byaw = RG.base_from_seed(tcp[0], tcp[1], ring, s[:, 0], s[:, 1], s[:, 2], np)
    x, y, _, yaw = world.box_poses[obj]
    c, sn = np.cos(yaw), np.sin(yaw)
    local = np.stack([c * (bx - x) + sn * (by - y), -sn * (bx - x) + c * (by - y), byaw - yaw], axis=1)
    box = spec.box(obj)
    cand = RC.candidate_features(local, RC.tool_point(d, box.size), spec.bottom(box), d, RC.surroundings(spec, obj),
                                 RC.grasp_yaw(d, box.size))
    p = np.where(cand[:, 0] > 0.5, base_probs(cand), -1.0)
    tried = 0
    for i in np.argsort(-p, kind="stable"):
        if p[i] < 0 or tried >= proposals:
            break
        q = streams.base_position(obj, g, s[i])
        if isinstance(q, Failed):         # the exact check disagrees with the footprint's
            continue
        tried += 1
        for _ in range(ik_tries):
            if not isinstance(streams.inverse_kinematics(obj, g, q, rng), Failed):
                return True
    return False


def _guide_job(args) -> tuple[str, int, int, float]:
    """guide_zeros on one shard: (shard, models, seeds, proposals, ik_tries) -> (scene, zeros
    guided, flipped, s)."""
    from treetamp.heuristics.nn import base_inputs

    src, models_dir, seeds, proposals, ik_tries = args
    models = _models(models_dir)

    def feasible(world, streams, arrays, obj, t, d, rng):
        reach = arrays["reach"][t, d]
        return guided_feasible(world, streams, world.spec, obj, d,
                               lambda c: models.base_probs(d, base_inputs(c, np.repeat(reach[None], len(c), 0))),
                               rng, seeds, proposals, ik_tries)

    return _zero_pass(src, "guided", "|guide", feasible)


@functools.lru_cache(maxsize=2)
def _models(models_dir):
    from treetamp.heuristics.nn import Models

    return Models.load(models_dir)


def _recheck_job(args) -> tuple[str, int, int, float]:
    """recheck_zeros on one shard: the dense sweep (labels.dense_feasible, the first n_dense
    bases of labels.DENSE_SWEEP) on the 0 labels in `only` whose reason is "base" or "ik",
    skipping a dense sweep already run on a pair; with `proposals` {(t, d): poses}, IK is
    also tried from those base poses (labels.poses_feasible)."""
    src, dst, n_dense, ik_tries, only, proposals = args
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World
    from treetamp.world.types import DIRECTIONS

    t0 = time.perf_counter()
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    label_seed = int(arrays["label_seed"])
    spec = D.shard_spec(arrays)
    direction, reason = arrays["direction"].copy(), arrays["reason"].copy()
    open_ = L.unproven_zeros(direction, reason)
    todo = [(t, d) for t, d in sorted(only) if open_[t, d]]
    swept = {(int(a), int(b)) for a, b in arrays.get("rechecked", np.zeros((0, 2), int))}
    proposed = {(int(a), int(b)) for a, b in arrays.get("proposals_checked", np.zeros((0, 2), int))}
    flipped = 0
    if todo:
        world = World(spec)
        try:
            streams = PickStreams(world)
            for t, d in todo:
                obj = str(arrays["targets"][t])
                ok, why = False, L.REASONS[reason[t, d]]
                if (t, d) not in swept:
                    ok, why = L.dense_feasible(world, streams, obj, DIRECTIONS[d],
                                               L.label_rng(spec.name, obj, d, label_seed, "|dense"),
                                               L.DENSE_SWEEP[:n_dense], ik_tries)
                if not ok and (t, d) in proposals:
                    ok = L.poses_feasible(world, streams, obj, DIRECTIONS[d],
                                          L.label_rng(spec.name, obj, d, label_seed, "|proposals"), proposals[(t, d)],
                                          ik_tries)
                if ok:
                    direction[t, d], reason[t, d] = 1, L.REASONS.index("ok")
                    flipped += 1
                elif L.REASONS[reason[t, d]] == "base":
                    reason[t, d] = L.REASONS.index(why)
        finally:
            world.close()
    arrays.update(direction=direction, reason=reason, label_version=np.array(L.LABEL_VERSION))
    arrays["rechecked"] = np.array(sorted(swept | set(only)), dtype=np.int16).reshape(-1, 2)
    if proposals:
        arrays["proposals_checked"] = np.array(sorted(proposed | set(proposals)), dtype=np.int16).reshape(-1, 2)
    D.write_shard(dst, arrays)
    return str(arrays["scene"]), len(todo), flipped, time.perf_counter() - t0


def run_shard_jobs(jobs, workers: int, label: str, quiet: bool, job=_recheck_job) -> tuple[int, int]:
    """Run `job` over jobs (spawned workers when workers > 1) with a progress line; returns
    (zeros checked, zeros found feasible)."""
    bar = ProgressLine(len(jobs), label=label, enabled=not quiet)
    n_todo = n_flip = 0
    pool = mp.get_context("spawn").Pool(workers) if workers > 1 else None
    try:
        for name, nt, nf, _dt in (pool.imap_unordered(job, jobs) if pool else map(job, jobs)):
            n_todo, n_flip = n_todo + nt, n_flip + nf
            bar.advance(1, f"{name} {nf}/{nt} flipped")
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        bar.close()
    return n_todo, n_flip
