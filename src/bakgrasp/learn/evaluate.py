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
from scipy.spatial import cKDTree
from sklearn.metrics import average_precision_score, precision_recall_curve

from .. import catalog, paper
from ..config import settings
from ..errors import MissingInput, StaleInput
from ..grasp import encode
from ..io import atomic_open, require_finite, write_json
from ..metrics import evaluate_metrics, write_metrics
from ..model import load_model, machine_info, model_space, score_grasps
from ..objects.store import ObjectRecord
from ..plotdata import write_pr
from ..progress import progress
from ..tracking import stage_run
from .baselines import Ranked, bootstrap_ci, chance, iou_matrix, nearest_transfer, novelty
from .dataset import Shards
from .train import pick_device

log = logging.getLogger(__name__)
PARAMS = ("evaluate", "perception", "emulate.camera", "gripper", "sim.label_samples", "paths")
PAPER = {"task": paper.TASK, "stability": paper.XI}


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


def run_evaluate(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    with stage_run("evaluate", cfg, PARAMS) as run:
        if (data / "model" / "model.pt").is_file():  # missing: evaluate() says so
            run.link_model(data / "model" / "model.pt", cfg)
        result = evaluate(cfg, data, reports)
        write_metrics(reports, "evaluate", evaluate_metrics(result))
        task, stability, k = result["task"], result["stability"], cfg.evaluate.precision_at
        flat = {f"{t}_{m}": v[m] for t, v in task.items() for m in ("maxF1", "MAP") if v[m] is not None}
        flat.update({f"{x}_{m}": v[m] for x, v in stability.items() for m in ("RMSE", f"P@{k}") if v[m] is not None})
        run.log_metrics({key.replace("@", "_at_"): val for key, val in flat.items()})
        for f in ("synthetic_eval.json", "synthetic_eval.md", "eval/pr_curves.png", "eval/objects.png"):
            run.log_artifact(reports / f)
    log.info(
        "evaluate: overall maxF1 %s MAP %s; RMSE %s",
        _f(task["overall"]["maxF1"]),
        _f(task["overall"]["MAP"]),
        [round(v["RMSE"], 3) for v in stability.values()],
    )
    return result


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


def evaluate_perceived(
    cfg: Any, data: Path, reports: Path, model, space, shards: Shards, test: list[int], device
) -> dict[str, Any]:
    """The perceived test set (:mod:`.perceived`): the test objects seen once by the emulate camera."""
    from ..sim.world import world
    from .perceived import perceived_object

    ev = cfg.evaluate
    per_task: dict[str, list] = {t: [] for t in catalog.TASKS}
    failed, errors, cands = [], [], []
    for o, i in enumerate(progress(test, desc="evaluate (perceived)", unit="obj", mininterval=1.0)):
        oid = shards.objects[i]["object_id"]
        rec = ObjectRecord.load(data / "objects" / f"{oid}.npz")
        seed = int(np.random.SeedSequence([ev.seed, *map(ord, oid)]).generate_state(1)[0])
        got = perceived_object(
            rec,
            model,
            space,
            cfg.perception,
            cfg.emulate.camera,
            cfg.gripper,
            world(),
            seed,
            cfg.sim.label_samples,
            device,
        )
        if "failed" in got:
            failed.append({"object_id": oid, "reason": got["failed"]})
            continue
        errors.append(got["surface_error_mm"])
        cands.append(got["candidates"])
        for t, name in enumerate(catalog.TASKS):
            m = got["zeta"][:, t] >= 0
            if m.any():
                per_task[name].append((o, got["zeta"][m, t], got["zeta_hat"][m, t], None))
    task, curves = task_metrics(per_task, len(test), ev, shards.folder)
    result = {
        "task": task,
        "stability": {},
        "protocol": f"perceived ({shards.index.get('protocol', 'objects')} split)",
        "perceived": {
            "objects": len(test) - len(failed),
            "failed": failed,
            "candidates_per_object": float(np.mean(cands)) if cands else None,
            "surface_error_mm": float(np.mean(errors)) if errors else None,
        },
        "test": {
            "objects": len(test),
            "grasps": int(sum(cands)),
            "categories": sorted({shards.objects[i]["category"] for i in test}),
        },
        "bootstrap": {"resamples": ev.bootstrap, "level": 0.95, "method": "percentile, over test objects"},
        "machine": machine_info(device, "auto"),
    }  # scoring's precision (TOGCNN.score)
    write_json(reports / "synthetic_eval.json", result)
    write_table(reports / "synthetic_eval.md", result, ev.precision_at)
    from .figures import pr_figure

    write_pr(reports, curves)
    pr_figure(
        curves,
        reports / "eval" / "pr_curves.png",
        f"perceived views, {result['protocol']}, {result['perceived']['objects']} objects",
    )
    return result


def _features(shards: Shards, i: int, d_scale: float) -> np.ndarray:
    rows = shards.rows(i)
    return encode(shards.x[rows], np.asarray(shards.objects[i]["transform"]), shards.resolution, d_scale)


class _Baseline:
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


def evaluate(cfg: Any, data: Path, reports: Path) -> dict[str, Any]:
    device = pick_device(cfg.evaluate.device)
    model, meta = load_model(data / "model" / "model.pt", device)
    d_scale = model_space(meta, data / "model" / "model.pt").d_scale
    shards = Shards(data / "shards")
    if meta.get("shards_hash") not in (None, shards.index["params_hash"]):
        raise StaleInput(
            f"{data / 'model' / 'model.pt'} was trained on other shards than {shards.folder} "
            f"({meta['shards_hash']} vs {shards.index['params_hash']}): run the train stage again"
        )
    test = shards.split(cfg.evaluate.split)
    if not test:
        raise MissingInput(f"no objects in the {cfg.evaluate.split!r} split of {shards.folder}")
    if cfg.evaluate.views == "perceived":
        return evaluate_perceived(
            cfg, data, reports, model, model_space(meta, data / "model" / "model.pt"), shards, test, device
        )
    train = shards.split("train")
    k = cfg.evaluate.precision_at
    ev = cfg.evaluate
    base = _Baseline(shards, train, test, d_scale)
    # per task: (object position, labels, CNN scores, baseline scores) of every test object
    per_task: dict[str, list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = {t: [] for t in catalog.TASKS}
    sq = np.zeros((len(test), 3))
    sq_base = np.zeros((len(test), 3))
    count = np.zeros(len(test))
    prec: dict[str, list[tuple[int, float, float]]] = {f"xi{j + 1}": [] for j in range(3)}
    scored = []
    for o, i in enumerate(progress(test, desc="evaluate", unit="obj", mininterval=1.0)):
        xi_hat, z_hat = score_object(model, shards, i, device, d_scale)
        require_finite(
            f"predictions of {data / 'model' / 'model.pt'} on {shards.objects[i]['object_id']}",
            np.concatenate([xi_hat, z_hat], axis=1),
        )
        z_base, xi_base = base.predict(i)
        rows = shards.rows(i)
        xi, zeta, outcome = np.asarray(shards.xi[rows]), np.asarray(shards.zeta[rows]), np.asarray(shards.outcome[rows])
        sq[o] = ((xi_hat - xi) ** 2).sum(axis=0)
        sq_base[o] = ((xi_base - xi) ** 2).sum(axis=0)
        count[o] = len(xi)
        for t, name in enumerate(catalog.TASKS):
            m = zeta[:, t] >= 0
            if not m.any():
                continue
            per_task[name].append((o, zeta[m, t], z_hat[m, t], z_base[m, t]))
            for j in range(3):
                r = precision_at(k, xi_hat[:, j], xi[:, j], outcome, z_hat[:, t])
                if r is not None:
                    prec[f"xi{j + 1}"].append((o, *r))
        scored.append((i, xi_hat, z_hat))
    groups = range(len(test))
    task, curves = task_metrics(per_task, len(test), ev, shards.folder)
    stability = {}
    for j in range(3):
        key = f"xi{j + 1}"
        pr = np.asarray(prec[key]) if prec[key] else None
        rmse = float(np.sqrt(sq[:, j].sum() / max(count.sum(), 1)))
        ci = {
            "RMSE": bootstrap_ci(
                groups,
                lambda w, j=j: float(np.sqrt((w * sq[:, j]).sum() / max((w * count).sum(), 1e-12))),
                ev.bootstrap,
                ev.seed,
            )
        }
        if pr is not None:
            own = pr[:, 0].astype(np.int64)
            ci[f"P@{k}"] = bootstrap_ci(
                groups,
                lambda w, own=own, pr=pr: float(np.average(pr[:, 1], weights=w[own])) if w[own].sum() > 0 else None,
                ev.bootstrap,
                ev.seed,
            )
        stability[key] = {
            "RMSE": rmse,
            f"P@{k}": None if pr is None else float(pr[:, 1].mean()),
            f"P@{k}_random": None if pr is None else float(pr[:, 2].mean()),
            "pairs": len(prec[key]),
            "baseline": {"RMSE": float(np.sqrt(sq_base[:, j].sum() / max(count.sum(), 1)))},
            "ci95": ci,
        }
    nearest = np.array([base.nearest(i) for i in test])
    result = {
        "task": task,
        "stability": stability,
        "protocol": shards.index.get("protocol", "objects"),
        "novelty": novelty(nearest, [shards.objects[i]["category"] for i in test]),
        "test": {
            "objects": len(test),
            "grasps": int(count.sum()),
            "categories": sorted({shards.objects[i]["category"] for i in test}),
        },
        "bootstrap": {"resamples": ev.bootstrap, "level": 0.95, "method": "percentile, over test objects"},
        "machine": machine_info(device, "auto"),
    }  # scoring's precision (TOGCNN.score)
    write_json(reports / "synthetic_eval.json", result)
    write_table(reports / "synthetic_eval.md", result, k)
    from .figures import objects_figure, pr_figure

    write_pr(reports, curves)
    pr_figure(
        curves, reports / "eval" / "pr_curves.png", f"test objects, protocol {result['protocol']}, {len(test)} objects"
    )
    objects_figure(shards, scored, reports / "eval" / "objects.png", n=cfg.evaluate.figure_objects, k=k)
    return result


def write_table(path: Path, r: dict[str, Any], k: int) -> None:
    """The paper's table layout with the chance level, the geometric baseline, 95 % intervals and the paper's
    numbers beside ours."""
    nv = r.get("novelty")
    near = (
        ""
        if nv is None
        else f"; their nearest training object's voxel IoU: median {nv['iou_median']:.3f} "
        f"(10–90 %: {nv['iou_q10']:.3f}–{nv['iou_q90']:.3f})"
    )
    lines = [
        f"# Synthetic evaluation (test split, protocol `{r['protocol']}`)",
        "",
        f"{r['test']['objects']} held-out objects, {r['test']['grasps']:,} grasps{near}. "
        "Intervals: 95 % bootstrap over test objects. Chance: the all-positive predictor. Baseline: "
        "nearest-neighbour transfer from the most similar training object. Paper: Antonova et al. 2018.",
        "",
        "| Task | maxF1 [95 % CI] | MAP [95 % CI] | chance maxF1 / MAP | baseline maxF1 / MAP | paper maxF1 | "
        "paper MAP |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in (*catalog.TASKS, "overall", "mean"):
        if t not in r["task"]:
            continue
        v = r["task"][t]
        p = PAPER["task"].get(t, ("–", "–"))
        name = f"**{t}**" if t in ("overall", "mean") else t
        if "ci95" in v:
            c, b = v["chance"], v.get("baseline", {"maxF1": None, "MAP": None})
            lines.append(
                f"| {name} | {_f(v['maxF1'])} {_ci(v['ci95']['maxF1'])} | {_f(v['MAP'])} {_ci(v['ci95']['MAP'])} | "
                f"{_f(c['maxF1'])} / {_f(c['MAP'])} | {_f(b['maxF1'])} / {_f(b['MAP'])} | {p[0]} | {p[1]} |"
            )
        else:
            lines.append(f"| {name} | {_f(v['maxF1'])} | {_f(v['MAP'])} | | | {p[0]} | {p[1]} |")
    lines += [
        "",
        f"| Stability | RMSE [95 % CI] | baseline RMSE | P@{k} [95 % CI] | P@{k} random ranking | paper RMSE | "
        "paper P@100 |",
        "|---|---|---|---|---|---|---|",
    ]
    for x, v in r["stability"].items():
        p = PAPER["stability"][x]
        lines.append(
            f"| ξ{x[-1]} | {_f(v['RMSE'])} {_ci(v['ci95']['RMSE'])} | {_f(v['baseline']['RMSE'])} | "
            f"{_f(v[f'P@{k}'])} {_ci(v['ci95'].get(f'P@{k}'))} | {_f(v[f'P@{k}_random'])} | {p[0]} | {p[1]} |"
        )
    lines += [
        "",
        f"P@{k}: among grasps predicted task-appropriate (ζ̂ > 0.5), the top {k} by ξ̂; relevant = a real "
        "grasp whose true ξ is at least the object's median over its grasps (docs/metrics.md).",
    ]
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def _ci(v) -> str:
    return "" if not v else f"[{v[0]:.3f}, {v[1]:.3f}]"


def _f(v: float | None) -> str:
    return "–" if v is None else f"{v:.3f}"
