"""`treetamp train DATA --out DIR`: fit the direction CNN and the base MLP with PyTorch (CPU).

Imports torch only here; `export` writes the weights to one .npz that nn.Models runs in NumPy.
Augmentation: every target is seen in its 4 quarter-turned views (the image rotated, the
side-direction labels, sizes and base features turned with it: see features.py).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from treetamp.heuristics import features as F
from treetamp.heuristics.metrics import binary_metrics
from treetamp.heuristics.nn import EMBED, HEAD_HIDDEN, base_inputs
from treetamp.heuristics.reach import N_BASE_IN, summarise


EMBED_DROPOUT = 0.5


def _torch():
    try:
        import torch
    except ImportError as exc:                        # pragma: no cover - depends on the install
        from treetamp.errors import InputError

        raise InputError("training needs PyTorch: pip install torch==2.13.0 (CPU build)", "<train>") from exc
    return torch


def build_models():
    torch = _torch()
    nn = torch.nn

    class Trunk(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            ch = (2, 16, 24, 32)
            for i in range(3):
                setattr(self, f"conv{i}", nn.Conv2d(ch[i], ch[i + 1], 3, padding=1))
            self.fc = nn.Linear(32 * 6 * 6, EMBED)

        def forward(self, x):
            for i in range(3):
                x = torch.nn.functional.max_pool2d(torch.relu(getattr(self, f"conv{i}")(x)), 2)
            return torch.relu(self.fc(x.flatten(1)))

    class DirectionNet(nn.Module):
        """Trunk + one head shared by the five directions (nn.py, "shared head")."""

        def __init__(self) -> None:
            super().__init__()
            self.trunk = Trunk()
            self.head0 = nn.Linear(EMBED + F.N_SCALARS + F.N_PER_DIRECTION + 5, HEAD_HIDDEN[0])
            self.head1 = nn.Linear(HEAD_HIDDEN[0], HEAD_HIDDEN[1])
            self.head2 = nn.Linear(HEAD_HIDDEN[1], 1)
            self.drop = nn.Dropout(EMBED_DROPOUT)   # the image trunk overfits without it

        def forward(self, img, scal, return_embedding: bool = False):
            e = self.trunk(img)
            n = e.shape[0]
            e_in = self.drop(e)
            per = F.per_direction_split(scal, torch.cat, lambda x, shape: x.reshape(shape))
            x = torch.cat([e_in[:, None].expand(n, 5, EMBED), scal[:, None, :F.N_SCALARS].expand(n, 5, F.N_SCALARS),
                           per, torch.eye(5)[None].expand(n, 5, 5)], 2)
            out = self.head2(torch.relu(self.head1(torch.relu(self.head0(x)))))[..., 0]
            return (out, e) if return_embedding else out

    class BaseNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.l0 = nn.Linear(N_BASE_IN + 1, 128)
            self.l1 = nn.Linear(128, 64)
            self.l2 = nn.Linear(64, 1)

        def forward(self, x):
            return self.l2(torch.relu(self.l1(torch.relu(self.l0(x)))))[:, 0]

    return DirectionNet, BaseNet


def augment_targets(data, summary: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(4T images, 4T scalars, 4T per-direction geometry (reach features, then the ring
    summary), 4T direction labels): k = 0..3 quarter turns, k-major."""
    imgs = data["images"].astype(np.float32)
    geom = np.concatenate([data["reach"], summary], axis=2)
    return (np.concatenate([np.rot90(imgs, k, axes=(2, 3)) for k in range(4)]).copy(),
            np.concatenate([F.rotate_scalars(data["scalars"], k) for k in range(4)]),
            np.concatenate([F.rotate_reach(geom, k) for k in range(4)]),
            np.concatenate([F.rotate_labels(data["direction"], k) for k in range(4)]))


def base_rows(data) -> tuple[np.ndarray, np.ndarray]:
    """Inputs of the base MLP (nn.base_inputs, then 1 for a top grasp; before normalisation)
    and labels. The features are relative to the target and the direction, so the quarter
    turns add nothing here."""
    t, d = data["base_target"], data["base_direction"].astype(int)
    top = (d == 0).astype(np.float32)[:, None]
    return (np.concatenate([base_inputs(data["base_candidate"], data["reach"][t, d]), top], axis=1),
            data["base_label"].astype(np.float32))


def ring_summary(torch, bnet, b_mean, b_std, grid: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(T, 5, N_SUMMARY): the trained base network over every target's ring grid, summarised
    (what nn.Models.summary computes at planning time), in batches of targets."""
    T = len(grid)
    out = np.zeros((T, 5, summarise(np.zeros((1, 1))).shape[-1]), np.float32)
    top = np.zeros((5, 1, 1), np.float32)
    top[0] = 1.0
    with torch.no_grad():
        for i in range(0, T, 64):
            g = grid[i:i + 64].astype(np.float32)
            n, _, ng, _ = g.shape
            ap = np.broadcast_to(reach[i:i + 64, :, None, :], (n, 5, ng, reach.shape[-1]))
            x = base_inputs(g.reshape(n * 5 * ng, -1), ap.reshape(n * 5 * ng, -1))
            x = np.concatenate([(x - b_mean) / b_std, np.broadcast_to(top[None], (n, 5, ng, 1)).reshape(-1, 1)], 1)
            p = torch.sigmoid(bnet(torch.from_numpy(x.astype(np.float32)))).numpy().reshape(n, 5, ng)
            out[i:i + n] = summarise(p * (g[..., 0] > 0.5))
    return out


def _fit(torch, net, loss_of, n: int, batch: int, epochs: int, lr: float,
         rng: np.random.Generator, log, t0: float) -> None:
    """Adam with a cosine schedule over minibatches drawn from `rng`; `loss_of(idx)` is the
    batch loss. One loop for both networks."""
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    for ep in range(epochs):
        net.train()
        order = torch.from_numpy(rng.permutation(n))
        tot = 0.0
        for i in range(0, n, batch):
            idx = order[i:i + batch]
            opt.zero_grad()
            loss = loss_of(idx)
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(idx)
        sched.step()
        log(f"  epoch {ep + 1}/{epochs} loss {tot / n:.4f} ({time.perf_counter() - t0:.0f} s)")


def train(data_dir, out, epochs_dir: int = 15, epochs_base: int = 30, seed: int = 0, threads: int = 2,
          log=print) -> dict:
    torch = _torch()
    from treetamp.heuristics import datagen as D

    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    # Late in training many weights and activations become denormal floats, which the CPU
    # handles ~10x slower: epochs took 11 s at first and 70 s at the end without this.
    torch.set_flush_denormal(True)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    data = D.load_dataset(data_dir, grids=True, workers=threads)
    T = len(data["scalars"])
    t_load = time.perf_counter() - t0
    log(f"loaded {T} targets with their ring grids ({t_load:.0f} s)")
    # ---- base network on the candidates' exact geometry; first, as the direction head sees
    # its summary of each ring
    xb, yb = base_rows(data)
    b_mean, b_std = xb[:, :-1].mean(0), xb[:, :-1].std(0) + 1e-3
    xb[:, :-1] = (xb[:, :-1] - b_mean) / b_std
    xb = xb.astype(np.float32)
    DirectionNet, BaseNet = build_models()
    bnet = BaseNet()
    XB, YB = torch.from_numpy(xb), torch.from_numpy(yb)
    log(f"base network: {len(yb)} samples, {100 * float(yb.mean()):.1f} % feasible")
    lossb = torch.nn.BCEWithLogitsLoss()
    _fit(torch, bnet, lambda idx: lossb(bnet(XB[idx]), YB[idx]), len(XB), 512, epochs_base,
         2e-3, rng, log, t0)
    bnet.eval()
    with torch.no_grad():
        pb = torch.sigmoid(bnet(XB)).numpy()
    summary = ring_summary(torch, bnet, b_mean, b_std, data["grid"], data["reach"])
    del data["grid"]
    t_base = time.perf_counter() - t0
    # ---- direction network
    imgs4, scal4, geom4, lab4 = augment_targets(data, summary)
    head4 = np.stack([F.head_inputs(im, sc, rc) for im, sc, rc in zip(imgs4, scal4, geom4)])
    s_mean, s_std = head4.mean(0), head4.std(0) + 1e-3
    dnet = DirectionNet()
    X = torch.from_numpy(imgs4)
    S = torch.from_numpy(((head4 - s_mean) / s_std).astype(np.float32))
    Y = torch.from_numpy(lab4.astype(np.float32))
    from treetamp.heuristics.evaluate import hand_fits

    # Only what the network is asked: shape-feasible directions whose hand probe succeeded.
    fits = hand_fits(data["reason"]) & (data["scalars"][:, 4:9] > 0.5)
    W = torch.from_numpy(np.concatenate([F.rotate_labels(fits, k) for k in range(4)]).astype(np.float32))
    log(f"direction network: {T} targets x 4 turns = {len(X)} images, {int(lab4.sum())} feasible of {lab4.size}")
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    _fit(torch, dnet, lambda idx: bce(dnet(X[idx], S[idx]), Y[idx], weight=W[idx], reduction="sum") / W[idx].sum().clamp(min=1),
         len(X), 128, epochs_dir, 3e-3, rng, log, t0)
    dnet.eval()
    with torch.no_grad():                 # training-set metrics: the unturned views (first T)
        logits = [dnet(X[i:min(i + 512, T)], S[i:min(i + 512, T)]).numpy() for i in range(0, T, 512)]
    elapsed = time.perf_counter() - t0
    pd = 1 / (1 + np.exp(-np.concatenate(logits))) * fits
    train_metrics = {"grasp_direction": binary_metrics(data["direction"].reshape(-1), pd.reshape(-1)),
                     "base_position": binary_metrics(yb, pb)}
    names = [str(d) for d in D.folders(data_dir)]
    meta = {"format": "treetamp-heuristics-models/1", "features": F.FEATURE_VERSION, "head": "shared",
            "train_data": names[0] if len(names) == 1 else names, "train_scene_seeds": [int(s) for s in data["scene_seeds"]],
            "train_scenes": int(len(data["scenes"])), "train_targets": int(T),
            "train_direction_labels": int(data["direction"].size), "train_base_labels": int(len(yb)),
            "train_seconds": round(elapsed, 1), "load_seconds": round(t_load, 1),
            "base_seconds": round(t_base - t_load, 1), "direction_seconds": round(elapsed - t_base, 1),
            "epochs": {"direction": epochs_dir, "base": epochs_base}, "torch": torch.__version__,
            "torch_seed": seed, "train_metrics": train_metrics}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    export(dnet, bnet, s_mean, s_std, b_mean, b_std, meta, out / "heuristics.npz")
    (out / "train_report.json").write_text(json.dumps(meta, indent=2) + "\n")
    log(f"trained in {elapsed:.0f} s; train metrics {train_metrics}; wrote {out / 'heuristics.npz'}")
    return meta


def export(dnet, bnet, s_mean, s_std, b_mean, b_std, meta: dict, path) -> None:
    """All weights (PyTorch names, prefixed dir./base.) and normalisation in one .npz."""
    arrays = {f"dir.{k}": v.detach().cpu().numpy().astype(np.float32) for k, v in dnet.state_dict().items()}
    arrays.update({f"base.{k}": v.detach().cpu().numpy().astype(np.float32) for k, v in bnet.state_dict().items()})
    arrays.update(scalar_mean=np.asarray(s_mean, np.float32), scalar_std=np.asarray(s_std, np.float32),
                  base_mean=np.asarray(b_mean, np.float32), base_std=np.asarray(b_std, np.float32))
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
