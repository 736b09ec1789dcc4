"""Accuracy and AUROC in NumPy (no scikit-learn)."""
from __future__ import annotations

import numpy as np


def auroc(y: np.ndarray, score: np.ndarray) -> float | None:
    """Area under the ROC curve (Mann-Whitney U with average ranks for ties); None if one class."""
    y = np.asarray(y).astype(bool).reshape(-1)
    s = np.asarray(score, dtype=np.float64).reshape(-1)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s), dtype=np.float64)
    sorted_s = s[order]
    i = 0
    while i < len(s):                        # average ranks over ties
        j = i
        while j + 1 < len(s) and sorted_s[j + 1] == sorted_s[i]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2 + 1
        i = j + 1
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def binary_metrics(y, prob, threshold: float = 0.5) -> dict:
    y = np.asarray(y).astype(bool).reshape(-1)
    prob = np.asarray(prob, dtype=np.float64).reshape(-1)
    a = auroc(y, prob)
    return {"accuracy": round(float(((prob >= threshold) == y).mean()), 4) if len(y) else None,
            "auroc": None if a is None else round(a, 4), "n": int(len(y))}
