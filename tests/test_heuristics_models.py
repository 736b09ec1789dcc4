"""Exported (NumPy) and PyTorch networks give the same outputs; metrics; the shipped file loads."""
import numpy as np
import pytest

from treetamp.heuristics import features as F
from treetamp.heuristics.metrics import auroc, binary_metrics
from treetamp.heuristics.nn import MODELS, Models
from treetamp.heuristics.reach import N_BASE_IN, N_CANDIDATE, N_REACH, N_SUMMARY


def test_auroc():
    assert auroc([0, 0, 1, 1], [0.1, 0.4, 0.35, 0.8]) == pytest.approx(0.75)
    assert auroc([0, 1], [0.5, 0.5]) == pytest.approx(0.5)
    assert auroc([1, 1], [0.2, 0.3]) is None
    m = binary_metrics([0, 1, 1], [0.2, 0.7, 0.4])
    assert m == {"accuracy": pytest.approx(0.6667), "auroc": 1.0, "n": 3}


def test_exported_equals_pytorch(tmp_path):
    torch = pytest.importorskip("torch", reason="PyTorch is only installed for training "
                                                "(pip install torch==2.13.0); the planner runs NumPy")
    from treetamp.heuristics.train import build_models, export

    torch.manual_seed(1)
    DirectionNet, BaseNet = build_models()
    d, b = DirectionNet().eval(), BaseNet().eval()
    rng = np.random.default_rng(0)
    s_mean, s_std = rng.normal(size=F.N_HEAD).astype(np.float32), rng.uniform(0.5, 2, F.N_HEAD).astype(np.float32)
    b_mean, b_std = rng.normal(size=N_BASE_IN).astype(np.float32), rng.uniform(0.5, 2, N_BASE_IN).astype(np.float32)
    export(d, b, s_mean, s_std, b_mean, b_std, {"test": True, "features": F.FEATURE_VERSION, "head": "shared"},
           tmp_path / "heuristics.npz")
    m = Models.load(tmp_path)
    imgs = rng.uniform(-0.8, 0.3, (3, 2, F.RES, F.RES)).astype(np.float32)
    sc = rng.uniform(0, 1, (3, 9)).astype(np.float32)
    sc[:, 4:9] = 1.0
    reach = rng.uniform(0, 1, (3, 5, N_REACH)).astype(np.float32)
    summary = rng.uniform(0, 1, (3, 5, N_SUMMARY)).astype(np.float32)
    geom = np.concatenate([reach, summary], axis=2)
    head = np.stack([F.head_inputs(i, s, r) for i, s, r in zip(imgs, sc, geom)])
    with torch.no_grad():
        lo, e = d(torch.from_numpy(imgs), torch.from_numpy((head - s_mean) / s_std), return_embedding=True)
    emb = m.embed(imgs)
    assert np.allclose(emb, e.numpy(), atol=1e-4)
    assert np.allclose(m.direction_logits(emb, head), lo.numpy(), atol=1e-4)
    probs, _ = m.direction_probs(imgs, sc, reach, summary)
    assert np.allclose(probs, 1 / (1 + np.exp(-lo.numpy())), atol=1e-5)
    feats = rng.normal(size=(7, N_BASE_IN)).astype(np.float32)
    dirs = np.array([0, 1, 2, 3, 4, 0, 1])
    x = np.concatenate([(feats - b_mean) / b_std, (dirs == 0).astype(np.float32)[:, None]], 1)
    with torch.no_grad():
        ref = b(torch.from_numpy(x)).numpy()
    assert np.allclose(m.base_logits(dirs, feats), ref, atol=1e-4)
    # The ring summary: the planner's NumPy version equals the one training computes.
    from treetamp.heuristics.train import ring_summary

    grid = rng.normal(size=(2, 5, 40, N_CANDIDATE)).astype(np.float32)
    grid[..., 0] = rng.uniform(size=(2, 5, 40)) > 0.3
    assert np.allclose(m.summary(grid, reach[:2]), ring_summary(torch, b, b_mean, b_std, grid, reach[:2]), atol=1e-4)


def test_shipped_models_load_without_torch():
    import subprocess
    import sys

    code = ("import sys; from treetamp.heuristics.nn import Models; m = Models.load(); "
            "import numpy as np; p, e = m.direction_probs(np.zeros((1, 2, 48, 48), np.float32), "
            f"np.array([[0.05, 0.05, 0.12, 0.7, 1, 1, 1, 1, 1]], np.float32), np.zeros((1, 5, {N_REACH}), np.float32), "
            f"np.zeros((1, 5, {N_SUMMARY}), np.float32)); "
            "assert p.shape == (1, 5) and 'torch' not in sys.modules; print('ok')")
    assert (MODELS / "heuristics.npz").exists()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert (MODELS / "MODEL_CARD.md").exists()


def test_two_labelled_sets_score_as_one_with_each_base_sample_on_its_own_target():
    from treetamp.heuristics.evaluate import family_table, merge_labels, score

    def part(n_targets: int, family: str, feasible: int) -> dict:
        rng = np.random.default_rng(n_targets)
        t = np.arange(n_targets).repeat(2)
        return {"images": rng.uniform(-0.1, 0.1, (n_targets, 2, F.RES, F.RES)).astype(np.float16),
                "scalars": np.tile(np.array([0.05, 0.05, 0.1, 0.7, 1, 1, 1, 1, 1], np.float32), (n_targets, 1)),
                "reach": rng.uniform(0, 1, (n_targets, 5, N_REACH)).astype(np.float32),
                "grid": np.zeros((n_targets, 5, 4, N_CANDIDATE), np.float16),
                "direction": np.full((n_targets, 5), feasible, np.int8), "reason": np.zeros((n_targets, 5), np.int8),
                "base_target": t.astype(np.int32), "base_direction": np.zeros(len(t), np.int8),
                "base_candidate": rng.uniform(0, 1, (len(t), N_CANDIDATE)).astype(np.float32),
                "base_label": np.full(len(t), feasible, np.int8), "base_sweep": np.zeros(len(t), bool),
                "target_family": np.full(n_targets, family, dtype=object),
                "target_scene": np.full(n_targets, family + "-0", dtype=object)}

    a, b = part(3, "open", 1), part(2, "kitchen", 0)
    both = merge_labels([a, b])
    assert len(both["scalars"]) == 5
    assert both["base_target"].tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
    assert (both["target_family"][both["base_target"]] == np.repeat(["open"] * 3 + ["kitchen"] * 2, 2)).all()
    res = score(Models.load(), both)
    per = res["per_family"]
    assert per["open"]["targets"] == 3 and per["kitchen"]["targets"] == 2
    assert per["open"]["base_position"]["n"] == 6 and per["kitchen"]["base_position"]["n"] == 4
    assert per["kitchen"]["grasp_direction"]["n"] == 10
    lines = family_table(res)
    assert [ln.split()[0] for ln in lines[1:]] == ["kitchen", "open"]
    assert merge_labels([a]) is a
