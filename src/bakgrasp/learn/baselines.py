"""What a score means: the chance level, a baseline that learns nothing, the test set's novelty, intervals.

* **chance** — the all-positive predictor (every grasp "suitable"): maxF1 = 2π/(1 + π), MAP = π for a
  positive share π of the (grasp, task) pairs.
* **label transfer** (:mod:`.transfer`) — nearest-neighbour and soft k-NN baselines built from these
  pieces: :func:`nearest_labels` pools neighbour lists, :func:`prefix_means` gives every k at once, and
  :func:`verdict` judges a predictor against them all from paired intervals.
* **novelty** — each test object's IoU with its most similar training object (1 = a copy).
* **intervals** — 95 % bootstrap intervals over test objects (``scipy.stats.bootstrap``, percentile
  method): objects are resampled with replacement and every metric recomputed on the pooled pairs, by
  weighting each object's pairs by its multiplicity (scikit-learn's metrics take sample weights).
"""

from __future__ import annotations

import warnings
from typing import Callable, Sequence

import numpy as np
from scipy import stats


def chance(y: np.ndarray) -> dict[str, float | None]:
    """The all-positive predictor's maxF1 and MAP, and the prevalence π."""
    if len(y) == 0:
        return {"maxF1": None, "MAP": None, "prevalence": None}
    pi = float(np.mean(y))
    return {"maxF1": 2 * pi / (1 + pi) if pi > 0 else 0.0, "MAP": pi, "prevalence": pi}


def iou_matrix(a: np.ndarray, b: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Voxel IoU [len(a), len(b)] of boolean grids a [M, D, D, D] and b [K, D, D, D] (one matrix product
    for the intersections: |a ∩ b| = a·b, |a ∪ b| = |a| + |b| − |a ∩ b|)."""
    B = np.asarray(b).reshape(len(b), -1).astype(np.float32)
    nb = B.sum(1)
    out = np.zeros((len(a), len(b)))
    for i in range(0, len(a), chunk):
        A = np.asarray(a[i : i + chunk]).reshape(-1, B.shape[1]).astype(np.float32)
        inter = A @ B.T
        union = A.sum(1)[:, None] + nb[None, :] - inter
        out[i : i + chunk] = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    return out


def novelty(iou_best: np.ndarray, categories: Sequence[str] | None = None) -> dict:
    """Quantiles of the test objects' nearest-training IoU, and (given each object's category) the
    per-category median under ``by_category``."""
    q = np.quantile(iou_best, [0.1, 0.5, 0.9]) if len(iou_best) else [np.nan] * 3
    out: dict = {"iou_q10": float(q[0]), "iou_median": float(q[1]), "iou_q90": float(q[2])}
    if categories is not None:
        by_cat: dict[str, list[float]] = {}
        for c, v in zip(categories, iou_best):
            by_cat.setdefault(c, []).append(float(v))
        out["by_category"] = {c: float(np.median(v)) for c, v in sorted(by_cat.items())}
    return out


def bootstrap_ci(
    groups: Sequence[int], statistic: Callable[[np.ndarray], object], resamples: int, seed: int, level: float = 0.95
):
    """Percentile bootstrap interval(s) over the objects ``groups`` (their indices): ``statistic(weights)``
    gets each object's multiplicity in a resample [len(groups)] and returns the metric — a number, or a
    tuple of numbers (one interval each; None: undefined) — and the result is ``[lo, hi]`` (or a list of
    them; None with fewer than two objects or where more than 5 % of the resamples leave it undefined)."""
    n = len(groups)
    probe = statistic(np.ones(n))
    multi = isinstance(probe, (tuple, list))
    k = len(probe) if multi else 1
    if n < 2:
        return [None] * k if multi else None

    def stat(idx: np.ndarray) -> np.ndarray:
        w = np.bincount(idx.astype(np.int64), minlength=n).astype(np.float64)
        v = statistic(w)
        return np.array([np.nan if x is None else float(x) for x in (v if multi else [v])])

    with warnings.catch_warnings():  # every resample equal (a tiny or saturated test set): [v, v], no warning
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap(
            (np.arange(n),),
            stat,
            n_resamples=resamples,
            confidence_level=level,
            method="percentile",
            vectorized=False,
            random_state=np.random.default_rng(seed),
        )
    # resamples where the metric is undefined (one class only) are left out, as long as they are rare
    dist = np.atleast_2d(res.bootstrap_distribution)
    out = []
    for d in dist:
        ok = np.isfinite(d)
        if ok.mean() < 0.95:
            out.append(None)
            continue
        lo, hi = np.percentile(d[ok], [50 * (1 - level), 50 * (1 + level)])
        out.append([float(lo), float(hi)])
    return out if multi else out[0]


class Ranked:
    """One set of (label, score) pairs sorted once by score, for maxF1 and average precision under many
    weightings (the bootstrap's resamples): scikit-learn's ``precision_recall_curve`` arithmetic — distinct
    score thresholds, weighted cumulative true/false positives, precision 0 where nothing is predicted,
    AP = Σ (R_k − R_{k−1})·P_k — without sorting again (a test checks it equals scikit-learn's).

    Kept rather than scikit-learn's ``sample_weight``, which sorts on every resample: measured on 409,500 pooled
    test grasps, 21 ms against 177 ms per resample, the same values to 2e-16 (``benchmarks/ranked_metrics.py``,
    ``reports/benchmarks/ranked_metrics.json``)."""

    def __init__(self, y: np.ndarray, s: np.ndarray):
        order = np.argsort(-np.asarray(s, dtype=np.float64), kind="mergesort")
        self.order = order
        self.y = np.asarray(y, dtype=np.float64)[order]
        ss = np.asarray(s, dtype=np.float64)[order]
        self.thresholds = np.r_[np.nonzero(np.diff(ss))[0], len(ss) - 1] if len(ss) else np.zeros(0, np.int64)

    def metrics(self, w: np.ndarray | None = None) -> tuple[float | None, float | None]:
        """(maxF1, AP) with pair weights ``w`` (in the original order; None: all 1)."""
        w = np.ones(len(self.y)) if w is None else np.asarray(w, dtype=np.float64)[self.order]
        tps = np.cumsum(self.y * w)[self.thresholds]
        fps = np.cumsum((1.0 - self.y) * w)[self.thresholds]
        if len(tps) == 0 or tps[-1] <= 0 or fps[-1] <= 0:  # one class only: undefined
            return None, None
        ps = tps + fps
        precision = np.divide(tps, ps, out=np.zeros_like(tps), where=ps != 0)
        recall = tps / tps[-1]
        f = np.where(precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-300), 0.0)
        ap = float(np.sum(np.diff(np.r_[0.0, recall]) * precision))
        return float(f.max()), ap


def nearest_labels(dists: Sequence[np.ndarray], labels: Sequence[np.ndarray], k: int) -> np.ndarray:
    """The labels [N, k, C] of the ``k`` nearest neighbours pooled over several neighbour lists (each
    ``dists[i]`` [N, k_i] with ``labels[i]`` [N, k_i, C]), nearest first (ties: the earlier list)."""
    d = np.concatenate(dists, axis=1)
    lab = np.concatenate(labels, axis=1)
    order = np.argsort(d, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(lab, order[:, :, None], axis=1)


def prefix_means(labels: np.ndarray, ks: Sequence[int]) -> dict[int, np.ndarray]:
    """``labels`` [N, K, C] ordered nearest first → {k: the mean of the first k} ([N, C]) for each k ≤ K: the
    soft k-NN prediction of every k in one pass."""
    c = np.cumsum(labels, axis=1, dtype=np.float64)
    return {k: c[:, min(k, labels.shape[1]) - 1] / min(k, labels.shape[1]) for k in ks}


def verdict(diff_ci: Sequence[Sequence[float] | None], higher_is_better: bool) -> str:
    """The verdict of a predictor against several others from the 95 % intervals of its paired differences
    (predictor − other, one interval per other, bootstrap over the same test objects):

    * ``"ahead"`` — every interval lies on the better side of 0 (it beats each, so the best of them too);
    * ``"behind"`` — some interval lies on the worse side of 0 (some other beats it);
    * ``"no difference shown"`` — otherwise, or when an interval is undefined.
    """
    if not diff_ci or any(ci is None for ci in diff_ci):
        return "no difference shown"
    better = [(lo, hi) if higher_is_better else (-hi, -lo) for lo, hi in diff_ci]  # > 0: the predictor is better
    if any(hi < 0 for _, hi in better):
        return "behind"
    if all(lo > 0 for lo, _ in better):
        return "ahead"
    return "no difference shown"
