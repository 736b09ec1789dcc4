"""The trained networks in plain NumPy: what the planner runs (it never imports PyTorch).

The weights are .npz files written by `heuristics.train.export` (PyTorch parameter names,
same layouts). Architecture (mirrored exactly by train.py):

- trunk: 3 x [conv 3x3 (padding 1) -> ReLU -> max-pool 2], flatten (C, H, W), linear -> ReLU:
  a (2, 48, 48) height-map pair -> an embedding of `EMBED` numbers.
- base network (an MLP): [normalised exact geometry of the candidate (reach.candidate_features:
  free footprint, shoulder-to-tool distance and height, angle off the face normal, reach over
  the table, forearm corridor, the wrist's turn, ...) and of the line behind the hand
  (approach.approach_features), 1 for a top grasp] -> linear -> ReLU -> linear -> ReLU ->
  linear -> 1 logit. No image: the geometry generalises (held-out AUROC 0.99 against 0.96
  for the version-1 network on the CNN embedding and coarse-map features).
- direction head, shared by the five directions (feature version 3): for direction d,
  [embedding, normalised scalars, d's normalised map features, reach and approach features
  and the base network's summary of d's ring grid (features.per_direction_split of
  features.head_inputs), one-hot d] -> linear -> ReLU -> linear -> ReLU -> linear -> d's
  logit. Sharing lets every side label teach the same "corridor and ring -> feasible"
  function; the summary (reach.summarise of the base network over reach.ring_grid) is the
  base network's answer to "is some base good", which the head corrects with the rest.
"""
from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MODELS = Path(__file__).resolve().parent.parent / "data" / "models"
EMBED = 64
HEAD_HIDDEN = (96, 48)            # the shared direction head (feature version 2)


@functools.lru_cache(maxsize=16)
def _im2col_index(n: int, c: int, h: int, w: int) -> np.ndarray:
    """Flat indices into the zero-padded (n, c, h+2, w+2) input of the (n*h*w, c*9) im2col
    matrix: one gather instead of sliding_window_view + transpose + copy (~4x faster, and
    the very same matrix, so the same product)."""
    shape = (n, h, w, c, 3, 3)
    ax = [np.arange(k).reshape([-1 if i == j else 1 for j in range(6)]) for i, k in enumerate(shape)]
    nn_, yy, xx, cc, dy, dx = ax
    idx = ((nn_ * c + cc) * (h + 2) + yy + dy) * (w + 2) + xx + dx      # broadcast to `shape`
    return idx.reshape(n * h * w, c * 9)


def conv3x3_relu_pool(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (N, C, H, W) -> maxpool2(relu(conv3x3(x, w) + b)), (N, O, H/2, W/2)."""
    n, c, h, wd = x.shape
    xp = np.zeros((n, c, h + 2, wd + 2), dtype=x.dtype)
    xp[:, :, 1:-1, 1:-1] = x
    cols = xp.reshape(-1)[_im2col_index(n, c, h, wd)]
    out = (cols @ w.reshape(w.shape[0], -1).T + b).reshape(n, h // 2, 2, wd // 2, 2, -1)
    # the max of the four before the ReLU: both are exact and commute, a quarter of the work
    out = np.maximum(np.maximum(out[:, :, 0, :, 0], out[:, :, 0, :, 1]),
                     np.maximum(out[:, :, 1, :, 0], out[:, :, 1, :, 1]))
    return np.maximum(out, 0.0).transpose(0, 3, 1, 2)                  # (N, O, H/2, W/2)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(z, -40, 40)))


@dataclass
class Models:
    """The direction and base networks as NumPy arrays, with their input normalisation."""

    p: dict[str, np.ndarray]
    meta: dict

    @classmethod
    def load(cls, folder=None) -> "Models":
        folder = Path(folder) if folder is not None else MODELS
        path = folder / "heuristics.npz"
        if not path.exists():
            from treetamp.errors import InputError

            raise InputError(f"no trained models at {path} (run `treetamp train`)", str(path))
        with np.load(path, allow_pickle=False) as z:
            p = {k: z[k].astype(np.float32) for k in z.files if k != "meta"}
            meta = json.loads(str(z["meta"]))
        from treetamp.heuristics.features import FEATURE_VERSION

        if int(meta.get("features", 0)) != FEATURE_VERSION:
            from treetamp.errors import InputError

            raise InputError(f"{path} was trained on feature version {meta.get('features')}, this treetamp "
                             f"computes version {FEATURE_VERSION}: retrain with `treetamp train`", str(path))
        return cls(p, meta)

    # ------------------------------------------------------------ direction network
    def embed(self, images: np.ndarray) -> np.ndarray:
        """(N, 2, 48, 48) -> (N, EMBED)."""
        x = np.asarray(images, dtype=np.float32)
        if x.ndim == 3:
            x = x[None]
        p = self.p
        for i in range(3):
            x = conv3x3_relu_pool(x, p[f"dir.trunk.conv{i}.weight"], p[f"dir.trunk.conv{i}.bias"])
        x = x.reshape(x.shape[0], -1)
        return np.maximum(x @ p["dir.trunk.fc.weight"].T + p["dir.trunk.fc.bias"], 0.0)

    def _scal(self, scalars: np.ndarray) -> np.ndarray:
        s = np.asarray(scalars, dtype=np.float32).reshape(-1, 9)
        return (s - self.p["scalar_mean"][:9]) / self.p["scalar_std"][:9]

    def direction_logits(self, emb: np.ndarray, head: np.ndarray) -> np.ndarray:
        """emb (N, EMBED), head (N, N_HEAD) = features.head_inputs per target."""
        p = self.p
        s = (np.asarray(head, np.float32) - p["scalar_mean"]) / p["scalar_std"]
        from treetamp.heuristics import features as F

        n = emb.shape[0]
        per = F.per_direction_split(s, lambda xs, axis: np.concatenate(xs, axis), np.reshape)
        x = np.concatenate([np.broadcast_to(emb[:, None], (n, 5, emb.shape[1])),
                            np.broadcast_to(s[:, None, :F.N_SCALARS], (n, 5, F.N_SCALARS)), per,
                            np.broadcast_to(np.eye(5, dtype=np.float32), (n, 5, 5))], 2)
        for i in range(2):
            x = np.maximum(x @ p[f"dir.head{i}.weight"].T + p[f"dir.head{i}.bias"], 0.0)
        return (x @ p["dir.head2.weight"].T + p["dir.head2.bias"])[..., 0]

    def direction_probs(self, images: np.ndarray, scalars: np.ndarray, reach: np.ndarray, summary: np.ndarray,
                        hand_fits: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(probabilities (N, 5), embeddings (N, EMBED)); reach (N, 5, N_REACH) from
        reach.target_reach_features, summary (N, 5, N_SUMMARY) from `summary`.
        Directions the deterministic checks rule out get probability 0: the box's shape
        (scalars[:, 4:9] == 0, sample-grasp-direction) and, when given, the hand probe of
        sample-grasp (hand_fits (N, 5) == 0). The network predicts the rest: base and IK."""
        from treetamp.heuristics.features import head_inputs

        images = np.asarray(images, dtype=np.float32).reshape(-1, 2, images.shape[-2], images.shape[-1])
        emb = self.embed(images)
        s = np.asarray(scalars, dtype=np.float32).reshape(emb.shape[0], -1)
        r = np.concatenate([np.asarray(reach, dtype=np.float32).reshape(emb.shape[0], 5, -1),
                            np.asarray(summary, dtype=np.float32).reshape(emb.shape[0], 5, -1)], axis=2)
        head = np.stack([head_inputs(im, sc, rc) for im, sc, rc in zip(images, s, r)])
        mask = s[:, 4:9] > 0.5
        if hand_fits is not None:
            mask = mask & (np.asarray(hand_fits).reshape(mask.shape) > 0.5)
        return _sigmoid(self.direction_logits(emb, head)) * mask, emb

    # ------------------------------------------------------------ base network
    def base_logits(self, direction: np.ndarray, feats: np.ndarray) -> np.ndarray:
        """One row per candidate: direction (n,) int, feats (n, N_BASE_IN) = base_inputs."""
        p = self.p
        f = (np.asarray(feats, dtype=np.float32) - p["base_mean"]) / p["base_std"]
        top = (np.asarray(direction, dtype=int).reshape(-1, 1) == 0).astype(np.float32)
        h = np.concatenate([f, top], axis=1)
        for i in range(2):
            h = np.maximum(h @ p[f"base.l{i}.weight"].T + p[f"base.l{i}.bias"], 0.0)
        return (h @ p["base.l2.weight"].T + p["base.l2.bias"])[:, 0]

    def base_probs(self, direction, feats) -> np.ndarray:
        """Probability that sample-base-position and IK succeed, per candidate; `direction`
        one int for all or one per row."""
        direction = np.broadcast_to(np.asarray(direction).reshape(-1), (len(feats),))
        return _sigmoid(self.base_logits(direction, feats))

    def grid_probs(self, grid: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """(N, 5, N_GRID): the base network over each direction's ring grid (reach.ring_grid,
        (N, 5, N_GRID, N_CANDIDATE)), 0 where the footprint is not free; reach (N, 5, N_REACH)
        gives each direction's approach features."""
        grid = np.asarray(grid, dtype=np.float32)
        n, nd, ng, _ = grid.shape
        # Only the free poses go through the network (about half; the others are 0 anyway).
        # A matrix product's rows do not depend on each other, but BLAS may round a row's last
        # bit differently for another row count: equal to ~1e-8, not bit for bit.
        t, di, gi = np.nonzero(grid[..., 0] > 0.5)
        out = np.zeros((n, nd, ng), dtype=np.float32)
        if len(t):
            reach = np.asarray(reach, np.float32)
            out[t, di, gi] = self.base_probs(di, base_inputs(grid[t, di, gi], reach[t, di]))
        return out

    def summary(self, grid: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """(N, 5, N_SUMMARY): grid_probs summarised (reach.summarise)."""
        from treetamp.heuristics.reach import summarise

        return summarise(self.grid_probs(grid, reach))


def base_inputs(candidate: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(n, N_BASE_IN) what the base network sees of a candidate: its reach.candidate_features
    and its direction's approach features (the last N_APPROACH columns of a reach row)."""
    from treetamp.heuristics.reach import N_APPROACH

    return np.concatenate([np.asarray(candidate, np.float32), np.asarray(reach, np.float32)[:, -N_APPROACH:]], axis=1)
