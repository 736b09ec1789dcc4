"""`treetamp datagen`: generate scenes, label them with the real streams, write .npz shards.

Layout of a dataset folder:
  manifest.json           families, scene seeds, label seed, counts, versions, command
  shards/NAME.npz         one labelled scene (labels.SceneLabels.arrays() + scene metadata)

A shard is written to a temporary name and renamed when complete, so a killed run keeps
every finished scene, and a re-run with the same arguments skips them (resumes).
"""
from __future__ import annotations

import functools
import json
import math
import multiprocessing as mp
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from treetamp.heuristics import features as F
from treetamp.heuristics import labels as L
from treetamp.progress import ProgressLine


def versions() -> dict[str, str]:
    import pybullet

    from treetamp import __version__ as tt

    return {"treetamp": str(tt), "numpy": np.__version__, "pybullet": str(getattr(pybullet, "__version__", "3.2.7")),
            "python": platform.python_version(), "features": str(F.FEATURE_VERSION), "labels": str(L.LABEL_VERSION)}


# Families only datagen makes (not `treetamp generate`'s): scenes as they stand in the middle
# of a plan, which no generated family starts in. "stacked": a stacking scene with its tower
# built part of the way, 1 to n-1 levels by the scene's index (boxes on boxes, a box with
# one on top, the top of a tower 5-20 cm above the table). "placed": scenes of the types that
# set boxes down with part of their plan done (midplan.py).
DATAGEN_FAMILIES = ("stacked", "placed")


def families() -> tuple[str, ...]:
    """Every family datagen can label: the generator's and DATAGEN_FAMILIES."""
    from treetamp.world.generate import FAMILIES

    return tuple(FAMILIES) + DATAGEN_FAMILIES


def scenes_of(family: str, count: int, seed: int) -> list:
    """generate_scenes(family, count, seed), or a DATAGEN_FAMILIES family's scenes (the same
    contract: deterministic, prefix-stable in the count)."""
    from treetamp.world.generate import generate_scenes

    if family == "stacked":
        return [_tower_built(s, i, seed) for i, s in enumerate(generate_scenes("stacking", count, seed))]
    if family == "placed":
        from treetamp.heuristics.midplan import midplan_scenes

        return midplan_scenes(count, seed)
    return generate_scenes(family, count, seed)


def _tower_built(spec, index: int, seed: int):
    """The stacking scene with the goal's tower (box0 on box1 on ... on box{n-1}) built from
    the bottom, `1 + index % (n-1)` boxes set on it, each a quarter turn off the box below
    (by the index: the 5 cm boxes fit on each other at any quarter turn)."""
    from dataclasses import replace

    from treetamp.world.scenario import Box

    boxes = list(spec.boxes)
    n = len(boxes)
    levels = 1 + index % (n - 1)
    for k in range(n - 2, n - 2 - levels, -1):
        below = boxes[k + 1]
        turn = (index + k) % 4
        yaw = math.remainder(below.pose[2] + turn * math.pi / 2, 2 * math.pi)
        boxes[k] = Box(boxes[k].name, below.name, (below.pose[0], below.pose[1], round(yaw, 6)), boxes[k].size)
    return replace(spec, name=f"stacked-{seed}-{index:03d}", family="stacked", boxes=tuple(boxes))


@functools.lru_cache(maxsize=64)
def _scenes_cached(family: str, count: int, seed: int) -> tuple:
    # A worker labels many scenes of a family: generating the family's `count` scenes once per
    # process, not once per scene (0.2-0.4 s a scene for the standard families: at 250 scenes
    # ~90 s per 1 s labelling job in clutter).
    return tuple(scenes_of(family, count, seed))


def scene_of(family: str, count: int, seed: int, index: int):
    """scenes_of(family, count, seed)[index], the list generated once per process."""
    return _scenes_cached(family, count, seed)[index]


def shard_spec(arrays: dict):
    """The scene a shard's arrays were labelled on, regenerated from (family, seed, index)."""
    fam, seed, index = str(arrays["family"]), int(arrays["scene_seed"]), int(arrays["scene_index"])
    # Scenes are generated in sequence from one rng: scene i costs all before it. Rounding the
    # count up to a power of two, cached, makes a process that reads many shards of a family
    # (relabel, search) generate ~2n scenes in all instead of n^2 / 2.
    spec = scene_of(fam, 1 << index.bit_length(), seed, index)
    assert spec.name == str(arrays["scene"]), (spec.name, arrays["scene"])
    return spec


# The manifest's lists of what was done to the folder: label runs, then the passes over its
# zeros (recheck.recheck_zeros, search_zeros, guide_zeros).
RECORDS = ("runs", "rechecks", "searches", "guided")


def read_manifest(folder) -> dict:
    path = Path(folder) / "manifest.json"
    return json.loads(path.read_text()) if path.exists() else {}


def record(folder, key: str, entry: dict) -> dict:
    """Append entry to the manifest's `key` list (one of RECORDS) and write it; -> entry."""
    manifest = read_manifest(folder)
    manifest.setdefault(key, []).append(entry)
    (Path(folder) / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return entry


def write_shard(path, arrays: dict) -> None:
    """Write a shard whole or not at all (a killed job leaves the old one or a .tmp file)."""
    path = Path(path)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def _job(args) -> tuple[str, int, int, float]:
    family, seed, index, count, label_seed, out, n_dense, ik_tries = args
    spec = scene_of(family, count, seed, index)
    t0 = time.perf_counter()
    lab = L.label_scene(spec, label_seed, dense=L.DENSE_SWEEP[:n_dense], dense_ik_tries=ik_tries)
    arrays = lab.arrays()
    # The labelling time per scene is kept so the model card can state what a rebuild costs.
    arrays.update(scene=np.array(spec.name), family=np.array(family), scene_seed=np.array(seed),
                  scene_index=np.array(index), label_seed=np.array(label_seed),
                  dense_bases=np.array(n_dense), dense_ik_tries=np.array(ik_tries),
                  feature_version=np.array(F.FEATURE_VERSION),
                  label_s=np.array(round(time.perf_counter() - t0, 3)))
    write_shard(Path(out) / "shards" / f"{spec.name}.npz", arrays)
    return spec.name, len(lab.targets), len(lab.base_label), time.perf_counter() - t0


def datagen(families, scenes: int, seed: int, out, workers: int = 2, label_seed: int = 0,
            quiet: bool = False, dense_bases: int | None = None, dense_ik_tries: int = L.DENSE_IK_TRIES) -> dict:
    """Label `scenes` scenes per family from generate_scenes(family, scenes, seed) ...
    dense_bases: the first so many seeds of labels.DENSE_SWEEP for a 0 label (default all)."""
    n_dense = len(L.DENSE_SWEEP) if dense_bases is None else int(dense_bases)
    out = Path(out)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    for tmp in (out / "shards").glob("*.tmp.npz"):
        tmp.unlink()
    manifest = {"format": "treetamp-heuristics-dataset/1", "families": list(families), "scenes_per_family": scenes,
                "scene_seed": seed, "label_seed": label_seed, "generator": "treetamp.heuristics.datagen.scenes_of"
                "(family, scenes, scene_seed)", "random_bases": L.RANDOM_BASES, "sweep_bases": len(L.SWEEP),
                "dense_sweep_bases": n_dense, "dense_ik_tries": dense_ik_tries,
                "image": {"res": F.RES, "fine_window_m": F.FINE_WINDOW, "coarse_window_m": F.COARSE_WINDOW},
                "versions": versions(), "command": " ".join(sys.argv)}
    old = read_manifest(out)
    # A run that adds scenes keeps the folder's history: its runs and every pass over its zeros.
    manifest.update({k: old[k] for k in RECORDS if k in old})
    manifest.setdefault("runs", [])
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    jobs = []
    # Index-major, so that a run stopped early leaves every family equally labelled.
    for i in range(scenes):
        for fam in families:
            name = f"{fam}-{seed}-{i:03d}"
            if not (out / "shards" / f"{name}.npz").exists():
                jobs.append((fam, seed, i, scenes, label_seed, str(out), n_dense, dense_ik_tries))
    total = len(families) * scenes
    bar = ProgressLine(total, done_before=total - len(jobs), label="labelling scenes", enabled=not quiet)
    t0 = time.perf_counter()
    n_t = n_b = 0
    if workers <= 1:
        results = map(_job, jobs)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(workers)
        results = pool.imap_unordered(_job, jobs)
    try:
        for name, nt, nb, _dt in results:
            n_t, n_b = n_t + nt, n_b + nb
            bar.advance(1, name)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        bar.close()
    manifest["elapsed_s"] = round(time.perf_counter() - t0, 1)
    manifest["scenes_labelled_this_run"] = len(jobs)
    manifest["shards"] = len(list((out / "shards").glob("*.npz")))
    manifest["runs"] = manifest["runs"] + [{"families": list(families), "scenes_per_family": scenes, "scene_seed": seed,
                                "label_seed": label_seed, "dense_sweep_bases": n_dense, "labelled": len(jobs), "elapsed_s": manifest["elapsed_s"]}]
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def shard_files(path) -> list[Path]:
    path = Path(path)
    files = sorted((path / "shards").glob("*.npz")) if path.is_dir() else [path]
    files = [f for f in files if not f.name.endswith(".tmp.npz")]
    if not files:
        from treetamp.errors import InputError

        raise InputError(f"no labelled scenes (shards/*.npz) in {path}", str(path))
    return files


def folders(path) -> list[Path]:
    """A dataset path (a folder or one .npz) or a list of them, as a list."""
    return [Path(path)] if isinstance(path, (str, Path)) else [Path(p) for p in path]


def dataset_files(path) -> list[Path]:
    """The shards of one or several dataset folders in one order by scene name (a shard is
    named after its scene), so training on folders A and B sees the same arrays in the same
    order as training on their shards gathered in one folder. A scene in two folders is
    refused before anything is read."""
    files = sorted((f for p in folders(path) for f in shard_files(p)), key=lambda f: f.name)
    twice = [b for a, b in zip(files, files[1:]) if a.name == b.name]
    if twice:
        from treetamp.errors import InputError

        raise InputError(f"scene {twice[0].stem} is in more than one of the dataset folders "
                         f"({len(twice)} such scenes): each scene may be trained on once", str(twice[0]))
    return files


def load_dataset(path, grids: bool = False, workers: int = 1) -> dict[str, np.ndarray]:
    """All shards of a dataset folder (or one .npz, or a list of either: a training set grown
    in a second folder) concatenated; base_target made global.
    grids: also the ring grid of every target ("grid", (T, 5, N_GRID, N_CANDIDATE) float16,
    reach.ring_grid on the regenerated scene), which the direction head's summary needs;
    computed by `workers` spawned processes (more than 1 needs the caller's main guard)."""
    files = dataset_files(path)
    add_reach(files)
    keys_t = ("images", "scalars", "reach", "direction", "reason")
    keys_b = ("base_direction", "base_features", "base_candidate", "base_seed", "base_label", "base_sweep")
    acc: dict[str, list] = {k: [] for k in keys_t + keys_b + ("base_target", "target_scene", "target_family")}
    offset = 0
    scenes = []
    for f in files:
        with np.load(f) as z:
            n = len(z["targets"])
            for k in keys_t + keys_b:
                acc[k].append(z[k])
            acc["base_target"].append(z["base_target"] + offset)
            acc["target_scene"].append(np.full(n, str(z["scene"]), dtype=object))
            acc["target_family"].append(np.full(n, str(z["family"]), dtype=object))
            scenes.append((str(z["scene"]), int(z["scene_seed"])))
            offset += n
    data = {k: np.concatenate(v) for k, v in acc.items()}
    data["scenes"] = np.array([s for s, _ in scenes])
    data["scene_seeds"] = np.array(sorted({s for _, s in scenes}))
    if grids:
        data["grid"] = dataset_grids(files, workers)
    return data


def specs_of(files) -> dict[str, object]:
    """{shard path: the regenerated scene} (generate_scenes is prefix-stable in the count)."""
    keys = {}
    for f in files:
        with np.load(f) as z:
            keys[str(f)] = (str(z["family"]), int(z["scene_seed"]), int(z["scene_index"]))
    need: dict[tuple[str, int], int] = {}
    for fam, seed, index in keys.values():
        need[(fam, seed)] = max(need.get((fam, seed), 0), index + 1)
    made = {k: scenes_of(k[0], n, k[1]) for k, n in need.items()}
    return {f: made[(fam, seed)][index] for f, (fam, seed, index) in keys.items()}


def grids_job(args) -> np.ndarray:
    from treetamp.heuristics import reach as RC

    spec, targets = args
    if not targets:
        return np.zeros((0, 5, RC.N_GRID, RC.N_CANDIDATE), np.float16)
    return np.stack([RC.ring_grid(spec, t) for t in targets]).astype(np.float16)


def dataset_grids(files, workers: int = 1) -> np.ndarray:
    """(T, 5, N_GRID, N_CANDIDATE) float16: reach.ring_grid of every target of the shards, in
    load_dataset's order (pure geometry, ~25 ms per target; spread over `workers`)."""
    from treetamp.heuristics import reach as RC

    specs = specs_of(files)
    jobs = []
    for f in files:
        with np.load(f) as z:
            jobs.append((specs[str(f)], [str(t) for t in z["targets"]]))
    jobs = [j for j in jobs if j[1]]
    if not jobs:
        return np.zeros((0, 5, RC.N_GRID, RC.N_CANDIDATE), np.float16)
    if workers > 1 and len(jobs) > 8:
        with mp.get_context("spawn").Pool(workers) as pool:
            parts = pool.map(grids_job, jobs, chunksize=8)
    else:
        parts = [grids_job(j) for j in jobs]
    return np.concatenate(parts)


def add_reach(files) -> int:
    """Write the reach and approach features and the base samples' candidate features
    (reach.py, feature version FEATURE_VERSION) into shards labelled before they existed (or
    by an older version): the scene is regenerated from the shard's (family, seed, index) and
    must render the very images stored in the shard, or the shard is refused (the generator
    has changed since: relabel it). Returns how many shards were upgraded."""
    from treetamp.errors import InputError
    from treetamp.heuristics import reach as RC

    todo = []
    for f in files:
        with np.load(f) as z:
            stored = int(z["feature_version"]) if "feature_version" in z.files else 0
            if stored != F.FEATURE_VERSION:
                todo.append(f)
    specs = specs_of(todo)
    for f in todo:
        with np.load(f) as z:
            arrays = {k: z[k] for k in z.files}
        spec = specs[str(f)]
        renderer = F.SceneRenderer(spec)
        try:
            for t, img in zip(arrays["targets"], arrays["images"]):
                same = spec.name == str(arrays["scene"]) and str(t) in {b.name for b in spec.boxes}
                if not same or np.abs(renderer.height_maps(str(t)) - img.astype(np.float32)).max() > 0.01:
                    raise InputError(f"shard {f.name} was labelled on a scene that generate_scenes no longer "
                                     "makes: move it away and label the scene again", str(f))
        finally:
            renderer.close()
        arrays["reach"] = np.stack([RC.target_reach_features(spec, str(t)) for t in arrays["targets"]]
                                   ) if len(arrays["targets"]) else np.zeros((0, 5, RC.N_REACH), np.float32)
        arrays["base_candidate"] = RC.candidates_of_samples(arrays["base_features"], arrays["base_direction"],
                                                           arrays["base_target"], spec, arrays["targets"])
        arrays["feature_version"] = np.array(F.FEATURE_VERSION)
        write_shard(f, arrays)
    return len(todo)
