"""The synthetic evaluation's metrics (paper Sec. 4.2) and its baseline (the stage: :mod:`bakgrasp.pipeline.evaluate`).

Task suitability, per task and overall: **maxF1** = max over thresholds of 2PR/(P+R) on scikit-learn's
``precision_recall_curve``, **MAP** = ``average_precision_score``; "overall" pools every applicable
(grasp, task) pair of the test objects, ``mean`` averages the six tasks.

Stability, per ξ_k: **RMSE** over every test grasp (failed grasps have ξ = 0), and **Precision@100**:
for every test object and applicable task, the grasps predicted task-appropriate (ζ̂ > 0.5) are ranked
by ξ̂_k and the top 100 kept; a grasp is *relevant* when it really is a grasp (outcome 3) whose true ξ_k is
at least the median ξ_k of that object's grasps (the better half of its stable grasps).  The precision is
averaged over (object, task) pairs.  The paper leaves the relevance threshold open; a per-object median
is scale-free (ξ ranges differ between a pen and a pan) and makes chance level visible: ``P@100_random``
is the relevant fraction of the same candidate sets, what a random ranking scores.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree
from sklearn.metrics import average_precision_score, precision_recall_curve

from .. import catalog
from ..errors import MissingInput
from ..grasp import encode
from ..model import score_grasps
from .baselines import Ranked, bootstrap_ci, chance, iou_matrix, nearest_transfer
from .dataset import Shards

log = logging.getLogger(__name__)


RECALL_GRID = np.linspace(0.0, 1.0, 101)  # the recalls of pr.csv (bakgrasp.pipeline.plotdata)


def interpolated_curve(y: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sklearn's PR curve's recalls (ascending) and the interpolated precision at each: the best at recall ≥ r."""
    p, r, _ = precision_recall_curve(y, s)
    order = np.argsort(r, kind="stable")
    r, p = r[order], p[order]
    return r, np.maximum.accumulate(p[::-1])[::-1]


def interpolated_pr(y: np.ndarray, s: np.ndarray, grid: np.ndarray = RECALL_GRID) -> np.ndarray:
    """Interpolated precision at each recall of ``grid``: the best precision at any recall ≥ r."""
    r, best = interpolated_curve(y, s)
    idx = np.searchsorted(r, grid, side="left")
    return np.where(idx < len(r), best[np.minimum(idx, len(r) - 1)], 0.0)


def max_f1(y: np.ndarray, s: np.ndarray) -> float:
    """Best F1 over all thresholds of the precision–recall curve."""
    p, r, _ = precision_recall_curve(y, s)
    f = np.where(p + r > 0, 2 * p * r / np.maximum(p + r, 1e-12), 0.0)
    return float(f.max())


def suitability(y: np.ndarray, s: np.ndarray) -> dict[str, float]:
    if len(y) == 0 or y.min() == y.max():  # undefined without both classes (null in the JSON report)
        return {"maxF1": None, "MAP": None, "pairs": int(len(y)), "positives": int(y.sum())}
    return {
        "maxF1": max_f1(y, s),
        "MAP": float(average_precision_score(y, s)),
        "pairs": int(len(y)),
        "positives": int(y.sum()),
    }


def precision_at(
    k: int, pred_xi: np.ndarray, true_xi: np.ndarray, outcome: np.ndarray, zeta_hat: np.ndarray, threshold: float = 0.5
) -> tuple[float, float] | None:
    """(P@k, chance level) of one object's grasps for one task and one ξ; None without candidates."""
    stable = outcome == 3
    if not stable.any():
        return None
    tau = float(np.median(true_xi[stable]))
    relevant = stable & (true_xi >= tau)
    cand = np.nonzero(zeta_hat > threshold)[0]
    if len(cand) == 0:
        return None
    top = cand[np.argsort(-pred_xi[cand], kind="stable")[:k]]
    return float(relevant[top].mean()), float(relevant[cand].mean())


def score_object(model, shards: Shards, i: int, device: torch.device, d_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(ξ̂ [N, 3], ζ̂ [N, 6]) for every grasp of object i, all tasks, one encoder pass."""
    return score_grasps(
        model, shards.voxels[i], shards.objects[i]["transform"], shards.x[shards.rows(i)], d_scale, device
    )


def split_scores(model, shards: Shards, ids: list[int], device: torch.device, d_scale: float) -> dict[str, float]:
    """The evaluation's headline numbers on one split (the train stage scores the validation split, so that
    a sweep compares models without touching the test split): pooled maxF1 and AP of ζ̂ over every task's
    labelled grasps, the mean AP over the tasks present (``MAP``), and RMSE of ξ̂1–ξ̂3."""
    ys: dict[int, list[np.ndarray]] = {}
    ss: dict[int, list[np.ndarray]] = {}
    sq, n = np.zeros(3), 0
    model.eval()
    for i in ids:
        xi_hat, z_hat = score_object(model, shards, i, device, d_scale)
        rows = shards.rows(i)
        xi, zeta = np.asarray(shards.xi[rows]), np.asarray(shards.zeta[rows])
        sq += ((xi_hat - xi) ** 2).sum(axis=0)
        n += len(xi)
        for t in range(zeta.shape[1]):
            m = zeta[:, t] >= 0
            if m.any():
                ys.setdefault(t, []).append(zeta[m, t])
                ss.setdefault(t, []).append(z_hat[m, t])
    out: dict[str, float] = {}
    per = [suitability(np.concatenate(ys[t]), np.concatenate(ss[t]))["MAP"] for t in sorted(ys)]
    per = [v for v in per if v is not None]
    if ys:
        pooled = suitability(
            np.concatenate([v for t in ys for v in ys[t]]), np.concatenate([v for t in ss for v in ss[t]])
        )
        if pooled["maxF1"] is not None:
            out.update(maxF1=pooled["maxF1"], AP_pooled=pooled["MAP"])
    if per:
        out["MAP"] = float(np.mean(per))
    if n:
        out.update({f"RMSE_xi{j + 1}": float(np.sqrt(sq[j] / n)) for j in range(3)})
    return out


def task_metrics(per_task: dict[str, list], n_objects: int, ev, where) -> tuple[dict[str, Any], dict]:
    """Per task and overall: maxF1, MAP, chance, the baseline's (when scored) and 95 % intervals over the
    objects; ``per_task[name]`` lists (object position, labels, scores, baseline scores or None)."""
    sets = {name: rows for name, rows in per_task.items() if rows}
    if not sets:
        raise MissingInput(f"no test object of {where} has task labels (all masked)")
    sets["overall"] = [r for rows in sets.values() for r in rows]
    task: dict[str, Any] = {}
    curves = {}
    for name, rows in sets.items():
        owner = np.concatenate([np.full(len(r[1]), r[0]) for r in rows])
        y, s = (np.concatenate([r[c] for r in rows]) for c in (1, 2))
        task[name] = suitability(y, s)
        task[name]["chance"] = chance(y)
        if all(r[3] is not None for r in rows):
            fb, apb = Ranked(y, np.concatenate([r[3] for r in rows])).metrics()
            task[name]["baseline"] = {"maxF1": fb, "MAP": apb}
        ranked = Ranked(y, s)
        ci = bootstrap_ci(
            range(n_objects), lambda w, ranked=ranked, owner=owner: ranked.metrics(w[owner]), ev.bootstrap, ev.seed
        )
        task[name]["ci95"] = {"maxF1": ci[0], "MAP": ci[1]}
        if name != "overall":
            curves[name] = (y, s)
    named = [task[t] for t in catalog.TASKS if t in task and task[t]["maxF1"] is not None]
    task["mean"] = (
        {"maxF1": float(np.mean([v["maxF1"] for v in named])), "MAP": float(np.mean([v["MAP"] for v in named]))}
        if named
        else {"maxF1": None, "MAP": None}
    )
    return task, curves


def _features(shards: Shards, i: int, d_scale: float) -> np.ndarray:
    rows = shards.rows(i)
    return encode(shards.x[rows], np.asarray(shards.objects[i]["transform"]), shards.resolution, d_scale)


class Baseline:
    """The geometric baseline's predictions for test objects (:mod:`.baselines`): per task, the most
    similar training object by voxel IoU among those the task applies to; per test grasp, the label and
    ξ of its nearest grasp there."""

    def __init__(self, shards: Shards, train: list[int], test: list[int], d_scale: float):
        self.shards, self.train, self.d_scale = shards, train, d_scale
        self.iou = iou_matrix(np.asarray(shards.voxels[test]) > 0, np.asarray(shards.voxels[train]) > 0)
        self.row = {i: r for r, i in enumerate(test)}
        self.has_task = np.array(
            [
                [bool((np.asarray(shards.zeta[shards.rows(j)][:, t]) >= 0).any()) for t in range(len(catalog.TASKS))]
                for j in train
            ]
        )
        self._trees: dict[int, tuple] = {}  # training object → (KD-tree of its grasp features, ζ, ξ)

    def nearest(self, i: int) -> float:
        return float(self.iou[self.row[i]].max())

    def _transfer(self, j: int, feats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ζ, ξ) of training object j's grasps nearest to ``feats`` (its tree built once)."""
        if j not in self._trees:
            rows = self.shards.rows(j)
            self._trees[j] = (
                cKDTree(_features(self.shards, j, self.d_scale)),
                np.asarray(self.shards.zeta[rows]),
                np.asarray(self.shards.xi[rows]),
            )
        tree, zeta, xi = self._trees[j]
        return nearest_transfer(feats, tree, zeta, xi)

    def predict(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(ζ scores [N, 6] (the neighbours' labels; 0 where none applies), ξ [N, 3]) for test object i."""
        feats = _features(self.shards, i, self.d_scale)
        sim = self.iou[self.row[i]]
        zeta = np.zeros((len(feats), len(catalog.TASKS)))
        _, xi = self._transfer(self.train[int(sim.argmax())], feats)
        for t in range(len(catalog.TASKS)):
            ok = self.has_task[:, t]
            if ok.any():
                j = self.train[int(np.where(ok, sim, -1).argmax())]
                z, _ = self._transfer(j, feats)
                zeta[:, t] = np.clip(z[:, t], 0, 1)
        return zeta, xi
