"""The ``evaluate`` stage: the synthetic evaluation table of the paper (Sec. 4.2) on the test split.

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
from pathlib import Path
from typing import Any

import numpy as np
import torch
from sklearn.metrics import average_precision_score, precision_recall_curve

from .. import catalog
from ..config import settings
from ..errors import MissingInput, StaleInput
from ..io import atomic_open, require_finite, write_json
from ..model import load_model, model_space
from ..tracking import stage_run
from ..grasp import encode
from .dataset import Shards
from .train import pick_device

log = logging.getLogger(__name__)
PARAMS = ("seed", "evaluate", "paths")
PAPER = {"task": {"handover": (0.892, 0.930), "screw": (0.988, 0.990), "cut": (0.764, 0.877),
                  "pour": (0.874, 0.963), "support": (0.952, 0.964), "pound": (0.940, 0.948),
                  "overall": (0.909, 0.943)},
         "stability": {"xi1": (0.184, 0.651), "xi2": (0.173, 0.902), "xi3": (0.206, 0.688)}}


def max_f1(y: np.ndarray, s: np.ndarray) -> float:
    """Best F1 over all thresholds of the precision–recall curve."""
    p, r, _ = precision_recall_curve(y, s)
    f = np.where(p + r > 0, 2 * p * r / np.maximum(p + r, 1e-12), 0.0)
    return float(f.max())


def suitability(y: np.ndarray, s: np.ndarray) -> dict[str, float]:
    if len(y) == 0 or y.min() == y.max():  # undefined without both classes (null in the JSON report)
        return {"maxF1": None, "MAP": None, "pairs": int(len(y)), "positives": int(y.sum())}
    return {"maxF1": max_f1(y, s), "MAP": float(average_precision_score(y, s)), "pairs": int(len(y)),
            "positives": int(y.sum())}


def precision_at(k: int, pred_xi: np.ndarray, true_xi: np.ndarray, outcome: np.ndarray, zeta_hat: np.ndarray,
                 threshold: float = 0.5) -> tuple[float, float] | None:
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


def score_object(model, shards: Shards, i: int, device: torch.device, d_scale: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(ξ̂ [N, 3], ζ̂ [N, 6]) for every grasp of object i, all tasks, one encoder pass."""
    rows = shards.rows(i)
    T = np.asarray(shards.objects[i]["transform"])
    feats = torch.from_numpy(encode(shards.x[rows], T, shards.resolution, d_scale)).to(device)
    vox = torch.from_numpy(np.asarray(shards.voxels[i], dtype=np.float32))[None, None].to(device)
    xi, z = model.score(vox, feats)
    return xi.float().cpu().numpy(), z.float().cpu().numpy()


def run_evaluate(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    with stage_run("evaluate", cfg, PARAMS) as run:
        result = evaluate(cfg, data, reports)
        task, stability, k = result["task"], result["stability"], cfg.evaluate.precision_at
        flat = {f"{t}_{m}": v[m] for t, v in task.items() for m in ("maxF1", "MAP") if v[m] is not None}
        flat.update({f"{x}_{m}": v[m] for x, v in stability.items() for m in ("RMSE", f"P@{k}") if v[m] is not None})
        run.log_metrics({key.replace("@", "_at_"): val for key, val in flat.items()})
        for f in ("synthetic_eval.json", "synthetic_eval.md", "eval/pr_curves.png", "eval/objects.png"):
            run.log_artifact(reports / f)
    log.info("evaluate: overall maxF1 %s MAP %s; RMSE %s", _f(task["overall"]["maxF1"]), _f(task["overall"]["MAP"]),
             [round(v["RMSE"], 3) for v in stability.values()])
    return result


def evaluate(cfg: Any, data: Path, reports: Path) -> dict[str, Any]:
    device = pick_device(cfg.evaluate.device)
    model, meta = load_model(data / "model" / "model.pt", device)
    d_scale = model_space(meta, data / "model" / "model.pt").d_scale
    shards = Shards(data / "shards")
    if meta.get("shards_hash") not in (None, shards.index["params_hash"]):
        raise StaleInput(f"{data / 'model' / 'model.pt'} was trained on other shards than {shards.folder} "
                         f"({meta['shards_hash']} vs {shards.index['params_hash']}): run the train stage again")
    test = shards.split(cfg.evaluate.split)
    if not test:
        raise MissingInput(f"no objects in the {cfg.evaluate.split!r} split of {shards.folder}")
    k = cfg.evaluate.precision_at
    per_task: dict[str, tuple[list, list]] = {t: ([], []) for t in catalog.TASKS}
    sq = np.zeros(3)
    n_grasps = 0
    prec: dict[str, list[tuple[float, float]]] = {f"xi{j + 1}": [] for j in range(3)}
    scored = []
    for i in test:
        xi_hat, z_hat = score_object(model, shards, i, device, d_scale)
        require_finite(f"predictions of {data / 'model' / 'model.pt'} on {shards.objects[i]['object_id']}",
                       np.concatenate([xi_hat, z_hat], axis=1))
        rows = shards.rows(i)
        xi, zeta, outcome = np.asarray(shards.xi[rows]), np.asarray(shards.zeta[rows]), np.asarray(shards.outcome[rows])
        sq += ((xi_hat - xi) ** 2).sum(axis=0)
        n_grasps += len(xi)
        for t, name in enumerate(catalog.TASKS):
            m = zeta[:, t] >= 0
            if not m.any():
                continue
            per_task[name][0].append(zeta[m, t])
            per_task[name][1].append(z_hat[m, t])
            for j in range(3):
                r = precision_at(k, xi_hat[:, j], xi[:, j], outcome, z_hat[:, t])
                if r is not None:
                    prec[f"xi{j + 1}"].append(r)
        scored.append((i, xi_hat, z_hat))
    task: dict[str, Any] = {}
    curves = {}
    for name, (ys, ss) in per_task.items():
        if ys:
            y, s = np.concatenate(ys), np.concatenate(ss)
            task[name] = suitability(y, s)
            curves[name] = (y, s)
    if not curves:
        raise MissingInput(f"no test object of {shards.folder} has task labels (all masked)")
    y_all = np.concatenate([c[0] for c in curves.values()])
    s_all = np.concatenate([c[1] for c in curves.values()])
    task["overall"] = suitability(y_all, s_all)
    named = [task[t] for t in catalog.TASKS if t in task and task[t]["maxF1"] is not None]
    task["mean"] = ({"maxF1": float(np.mean([v["maxF1"] for v in named])), "MAP": float(np.mean([v["MAP"] for v in named]))}
                    if named else {"maxF1": None, "MAP": None})
    rmse = np.sqrt(sq / max(n_grasps, 1))
    stability = {}
    for j in range(3):
        key = f"xi{j + 1}"
        pr = np.asarray(prec[key]) if prec[key] else None
        stability[key] = {"RMSE": float(rmse[j]), f"P@{k}": None if pr is None else float(pr[:, 0].mean()),
                          f"P@{k}_random": None if pr is None else float(pr[:, 1].mean()), "pairs": len(prec[key])}
    result = {"task": task, "stability": stability,
              "test": {"objects": len(test), "grasps": n_grasps,
                       "categories": sorted({shards.objects[i]["category"] for i in test})}}
    write_json(reports / "synthetic_eval.json", result)
    write_table(reports / "synthetic_eval.md", result, k)
    from .figures import objects_figure, pr_figure

    pr_figure(curves, reports / "eval" / "pr_curves.png")
    objects_figure(shards, scored, reports / "eval" / "objects.png", n=cfg.evaluate.figure_objects, k=k)
    return result


def write_table(path: Path, r: dict[str, Any], k: int) -> None:
    """The paper's table layout with the paper's numbers beside ours."""
    lines = ["# Synthetic evaluation (test split)", "",
             f"{r['test']['objects']} held-out objects, {r['test']['grasps']:,} grasps. Paper: Antonova et al. "
             "2018, Table (CNN evaluation on synthetic test set).", "",
             "| Task | maxF1 | MAP | paper maxF1 | paper MAP |", "|---|---|---|---|---|"]
    for t in (*catalog.TASKS, "overall", "mean"):
        if t not in r["task"]:
            continue
        v = r["task"][t]
        p = PAPER["task"].get(t, ("–", "–"))
        name = f"**{t}**" if t in ("overall", "mean") else t
        lines.append(f"| {name} | {_f(v['maxF1'])} | {_f(v['MAP'])} | {p[0]} | {p[1]} |")
    lines += ["", f"| Stability | RMSE | P@{k} | P@{k} random ranking | paper RMSE | paper P@100 |",
              "|---|---|---|---|---|---|"]
    for x, v in r["stability"].items():
        p = PAPER["stability"][x]
        lines.append(f"| ξ{x[-1]} | {_f(v['RMSE'])} | {_f(v[f'P@{k}'])} | {_f(v[f'P@{k}_random'])} | {p[0]} | {p[1]} |")
    lines += ["", f"P@{k}: among grasps predicted task-appropriate (ζ̂ > 0.5), the top {k} by ξ̂; relevant = a real "
              "grasp whose true ξ is at least the object's median over its grasps (docs/metrics.md)."]
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def _f(v: float | None) -> str:
    return "–" if v is None else f"{v:.3f}"
