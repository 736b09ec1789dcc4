"""`treetamp eval-model`: label scenes with the simulator and score the shipped networks on them.

SCENES is a family name (scenes from datagen.scenes_of(FAMILY, --count, --seed)), a folder of
scenario files, one scenario file, or a dataset folder written by `treetamp datagen`
(already labelled: read, not re-labelled); several of them are scored as one set
(`merge_labels`), so two held-out sets give one figure per family. Base metrics use the
uniform base samples only (the sweep that certifies a 0 direction label is left out: it is
not what a policy samples).
"grasp_direction" counts every (target, direction), as the issue's aim is stated;
"grasp_direction_predicted" only those the network decides (not ruled out by the box's shape
or the hand probe).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from treetamp.heuristics.metrics import binary_metrics
from treetamp.heuristics.nn import Models, base_inputs


def hand_fits(reason: np.ndarray) -> np.ndarray:
    """(T, 5) whether sample-grasp found a grasp on a box free to be picked (the hand probe
    is part of every label: a label's reason is "geometry" or "grasp" exactly when it did
    not; "covered" when a box stands on the target, which the planner never picks)."""
    from treetamp.heuristics.labels import REASONS

    return ~np.isin(reason, [REASONS.index("geometry"), REASONS.index("grasp"), REASONS.index("covered")])


def predict(models: Models, data) -> tuple[np.ndarray, np.ndarray]:
    """(direction probabilities (T, 5), base probabilities (B,)) for labelled arrays with their
    ring grids (load_dataset(..., grids=True) or label_specs)."""
    pd = []
    for i in range(0, len(data["scalars"]), 64):
        j = slice(i, i + 64)
        summary = models.summary(data["grid"][j], data["reach"][j])
        p, _ = models.direction_probs(data["images"][j].astype(np.float32), data["scalars"][j], data["reach"][j],
                                      summary, hand_fits(data["reason"][j]))
        pd.append(p)
    pd = np.concatenate(pd) if pd else np.zeros((0, 5))
    t, d = data["base_target"], data["base_direction"].astype(int)
    pb = models.base_probs(d, base_inputs(data["base_candidate"], data["reach"][t, d])) if len(t) else np.zeros(0)
    return pd, pb


def score(models: Models, data) -> dict:
    pd, pb = predict(models, data)
    uni = ~data["base_sweep"].astype(bool)
    out = {"grasp_direction": binary_metrics(data["direction"].reshape(-1), pd.reshape(-1)),
           "base_position": binary_metrics(data["base_label"][uni], pb[uni])}
    # The same, over the directions the network actually decides: those neither the box's
    # shape nor the hand probe rules out (the others are exact zeros, right by construction).
    open_ = hand_fits(data["reason"]) & (data["scalars"][:, 4:9] > 0.5)
    out["grasp_direction_predicted"] = binary_metrics(data["direction"][open_], pd[open_])
    fams = data.get("target_family")
    if fams is not None and len(fams):
        per = {}
        bfam = fams[data["base_target"]]
        for f in sorted(set(fams)):
            m = fams == f
            mb = (bfam == f) & uni
            per[f] = {"grasp_direction": binary_metrics(data["direction"][m].reshape(-1), pd[m].reshape(-1)),
                      "grasp_direction_predicted": binary_metrics(data["direction"][m][open_[m]], pd[m][open_[m]]),
                      "base_position": binary_metrics(data["base_label"][mb], pb[mb]),
                      "targets": int(m.sum()), "scenes": len(set(data["target_scene"][m]))}
        out["per_family"] = per
    return out


def label_specs(specs, label_seed: int = 0, progress: bool = True) -> dict:
    """Label scenes in this process into the arrays load_dataset returns."""
    from treetamp.heuristics.labels import label_scene
    from treetamp.heuristics.reach import N_CANDIDATE, N_GRID, ring_grid
    from treetamp.progress import ProgressLine

    bar = ProgressLine(len(specs), label="labelling scenes", enabled=progress)
    acc: dict[str, list] = {}
    offset = 0
    for spec in specs:
        lab = label_scene(spec, label_seed).arrays()
        n = len(lab["targets"])
        lab["base_target"] = lab["base_target"] + offset
        lab["target_family"] = np.full(n, spec.family, dtype=object)
        lab["target_scene"] = np.full(n, spec.name, dtype=object)
        lab["grid"] = np.stack([ring_grid(spec, str(t)) for t in lab["targets"]]).astype(np.float16) if n else \
            np.zeros((0, 5, N_GRID, N_CANDIDATE), np.float16)
        offset += n
        for k, v in lab.items():
            acc.setdefault(k, []).append(v)
        bar.advance(1, spec.name)
    bar.close()
    return {k: np.concatenate(v) for k, v in acc.items()}


def merge_labels(parts: list[dict]) -> dict:
    """Labelled arrays of several sets as one: rows concatenated, each part's base samples
    pointing at its own targets (base_target offset by the targets before it)."""
    if len(parts) == 1:
        return parts[0]
    out: dict[str, list] = {}
    offset = 0
    for part in parts:
        for k, v in part.items():
            out.setdefault(k, []).append(v + offset if k == "base_target" else v)
        offset += len(part["scalars"])
    return {k: np.concatenate(v) for k, v in out.items()}


def _num(v, width: int) -> str:
    return f"{v:{width}.3f}" if v is not None else f"{'-':>{width}s}"


def family_table(res: dict) -> list[str]:
    """Lines of per-family figures (what the issue's aims are stated on)."""
    lines = [f"{'family':14s} {'targets':>7s} {'dir. n':>6s} {'dir. acc':>8s} {'dir. AUROC':>10s} {'base n':>6s} "
             f"{'base AUROC':>10s}"]
    for f, m in sorted(res.get("per_family", {}).items()):
        d, b = m["grasp_direction"], m["base_position"]
        lines.append(f"{f:14s} {m['targets']:7d} {d['n']:6d} {_num(d['accuracy'], 8)} {_num(d['auroc'], 10)} "
                     f"{b['n']:6d} {_num(b['auroc'], 10)}")
    return lines


def load_for_eval(scenes: str, count: int, seed: int, label_seed: int = 0, progress: bool = True) -> dict:
    from treetamp.errors import InputError
    from treetamp.heuristics.datagen import families, scenes_of

    FAMILIES = families()
    path = Path(scenes)
    if scenes in FAMILIES:
        return label_specs(scenes_of(scenes, count, seed), label_seed, progress)
    if path.is_dir() and (path / "shards").is_dir():
        from treetamp.heuristics.datagen import load_dataset

        return load_dataset(path, grids=True)
    if path.is_dir() or path.is_file():
        from treetamp.world.scenario import load_scenario

        files = sorted(path.glob("*.yaml")) if path.is_dir() else [path]
        if not files:
            raise InputError(f"no scenario files (*.yaml) in {path}", str(path))
        return label_specs([load_scenario(f) for f in files], label_seed, progress)
    raise InputError(f"{scenes!r} is neither a family ({', '.join(FAMILIES)}), a scenario file, "
                     "nor a folder of them", scenes)
