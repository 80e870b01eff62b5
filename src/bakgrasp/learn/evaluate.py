"""The synthetic evaluation's metrics (paper Sec. 4.2) and the network's comparison with the baselines.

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
from typing import Any, Callable

import numpy as np
import torch
from scipy import stats
from sklearn.metrics import average_precision_score, precision_recall_curve

from .. import catalog
from ..errors import MissingInput
from ..model import score_grasps
from ..planner.ranking import candidate_set, checked, product_top, top_k
from ..sim.kinematic import GRASP, OUTCOMES
from .baselines import Ranked, bootstrap_ci, chance, verdict
from .dataset import Shards

log = logging.getLogger(__name__)


RECALL_GRID = np.linspace(0.0, 1.0, 101)  # the recalls of the PR plot data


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


# ------------------------------------------------------------------ the network against the baselines

TOP = 10  # the top-10 experiment's list length (paper Sec. 4.3)


def _differences(values: list) -> list:
    """[value 0 − value j for j ≥ 1] (None where either is undefined)."""
    return [None if values[0] is None or v is None else values[0] - v for v in values[1:]]


def _bootstrap_groups(n_objects: int, stat: Callable[[np.ndarray], list], ev) -> list[tuple[list, list]]:
    """``stat(w)`` → one list of values (one per predictor) per metric; → per metric (the values' 95 %
    intervals, the paired differences' intervals: predictor 0 − each other), from one bootstrap over the
    test objects."""
    sizes = [len(g) for g in stat(np.ones(n_objects))]

    def flat(w: np.ndarray) -> tuple:
        return tuple(x for g in stat(w) for x in (*g, *_differences(list(g))))

    ci = bootstrap_ci(range(n_objects), flat, ev.bootstrap, ev.seed)
    out, at = [], 0
    for size in sizes:
        out.append((ci[at : at + size], ci[at + size : at + 2 * size - 1]))
        at += 2 * size - 1
    return out


def _comparison(names: list[str], point: list, ci: list, diff_ci: list, higher_is_better: bool) -> dict:
    """The first predictor against the others on one metric: each value with its interval, the best other
    on the test objects, the paired differences' intervals and the :func:`.baselines.verdict`."""
    ok = [(n, v) for n, v in zip(names[1:], point[1:]) if v is not None]
    best = (max if higher_is_better else min)(ok, key=lambda nv: nv[1])[0] if ok else None
    return {
        "values": {n: {"value": v, "ci95": c} for n, v, c in zip(names, point, ci)},
        "best_baseline": best,
        "diff_ci95": dict(zip(names[1:], diff_ci)),
        "verdict": verdict(diff_ci, higher_is_better),
    }


def _weighted(v: np.ndarray, w: np.ndarray) -> float | None:
    ok = np.isfinite(v) & (w > 0)
    return float(np.average(v[ok], weights=w[ok])) if ok.any() else None


def compare_tasks(objects: list[dict], names: list[str], ev) -> tuple[dict, dict]:
    """Per task and pooled (``overall``): maxF1 and MAP of every predictor, with intervals and the verdicts
    of ``names[0]`` against the rest; and the first predictor's (labels, scores) per task for the figures."""
    rows: dict[str, list] = {t: [] for t in catalog.TASKS}
    for o, ob in enumerate(objects):
        for t, name in enumerate(catalog.TASKS):
            m = ob["zeta"][:, t] >= 0
            if m.any():
                rows[name].append((o, ob["zeta"][m, t], [ob["pred"][p][0][m, t] for p in names]))
    sets = {t: r for t, r in rows.items() if r}
    if not sets:
        raise MissingInput("no test object has task labels (all masked)")
    sets["overall"] = [r for rs in sets.values() for r in rs]
    task, curves = {}, {}
    for name, rs in sets.items():
        owner = np.concatenate([np.full(len(r[1]), r[0]) for r in rs])
        y = np.concatenate([r[1] for r in rs])
        scores = [np.concatenate([r[2][p] for r in rs]) for p in range(len(names))]
        ranked = [Ranked(y, s) for s in scores]
        point = [r.metrics() for r in ranked]

        def stat(w, ranked=ranked, owner=owner):
            m = [r.metrics(w[owner]) for r in ranked]
            return [[v[0] for v in m], [v[1] for v in m]]

        (f_ci, f_diff), (ap_ci, ap_diff) = _bootstrap_groups(len(objects), stat, ev)
        task[name] = {
            "maxF1": point[0][0],
            "MAP": point[0][1],
            "chance": chance(y),
            "baseline": {"maxF1": point[1][0], "MAP": point[1][1]},  # the nearest-neighbour transfer
            "ci95": {"maxF1": f_ci[0], "MAP": ap_ci[0]},
            "compare": {
                "maxF1": _comparison(names, [v[0] for v in point], f_ci, f_diff, True),
                "MAP": _comparison(names, [v[1] for v in point], ap_ci, ap_diff, True),
            },
        }
        if name != "overall":
            curves[name] = (y, scores[0])
    named = [task[t] for t in catalog.TASKS if t in task and task[t]["maxF1"] is not None]
    task["mean"] = {m: float(np.mean([v[m] for v in named])) if named else None for m in ("maxF1", "MAP")}
    return task, curves


def compare_stability(objects: list[dict], names: list[str], ev, k: int) -> dict:
    """Per ξ: RMSE of every predictor with intervals and verdicts, and the first predictor's P@k."""
    sq = np.array([[((ob["pred"][p][1] - ob["xi"]) ** 2).sum(axis=0) for p in names] for ob in objects])
    count = np.array([len(ob["xi"]) for ob in objects], dtype=np.float64)

    def stat(w):
        tot = max(float((w * count).sum()), 1e-12)
        return [[float(np.sqrt((w * sq[:, p, j]).sum() / tot)) for p in range(len(names))] for j in range(3)]

    point = stat(np.ones(len(objects)))
    groups = _bootstrap_groups(len(objects), stat, ev)
    out = {}
    for j in range(3):
        prec = []
        for o, ob in enumerate(objects):
            zeta_hat, xi_hat = ob["pred"][names[0]]
            for t in range(len(catalog.TASKS)):
                r = precision_at(k, xi_hat[:, j], ob["xi"][:, j], ob["outcome"], zeta_hat[:, t])
                if (ob["zeta"][:, t] >= 0).any() and r is not None:
                    prec.append((o, *r))
        pr = np.asarray(prec) if prec else None
        ci = {"RMSE": groups[j][0][0]}
        if pr is not None:
            own = pr[:, 0].astype(np.int64)
            ci[f"P@{k}"] = bootstrap_ci(
                range(len(objects)), lambda w, own=own, pr=pr: _weighted(pr[:, 1], w[own]), ev.bootstrap, ev.seed
            )
        out[f"xi{j + 1}"] = {
            "RMSE": point[j][0],
            f"P@{k}": None if pr is None else float(pr[:, 1].mean()),
            f"P@{k}_random": None if pr is None else float(pr[:, 2].mean()),
            "pairs": len(prec),
            "baseline": {"RMSE": point[j][1]},
            "ci95": ci,
            "compare": {"RMSE": _comparison(names, point[j], groups[j][0], groups[j][1], False)},
        }
    return out


def top_precision(zeta_hat: np.ndarray, xi_hat: np.ndarray, relevant: np.ndarray, min_candidates: int) -> float:
    """The share of relevant grasps among the planner's top 10 (:mod:`bakgrasp.planner.ranking`: the pool
    of ζ̂ > 0.5, or the ``min_candidates`` best by ζ̂; then the highest ξ̂2)."""
    everything = np.ones(len(zeta_hat), dtype=bool)
    top = top_k(xi_hat, candidate_set(everything, everything, zeta_hat, min_candidates), TOP)
    return float(relevant[top].mean())


def compare_ranking(objects: list[dict], names: list[str], ev, min_candidates: int) -> dict:
    """What the top-10 experiment and k_φ consume: per object the Spearman correlation of ξ̂2 with ξ2 (mean
    over objects), and per (object, task) the precision of the planner's top 10 against the simulated labels
    (relevant = a held grasp, outcome GRASP, on a part suitable for the task), for every predictor."""
    rho = np.array(
        [[_spearman(ob["pred"][p][1][:, 1], ob["xi"][:, 1]) for p in names] for ob in objects], dtype=np.float64
    )
    pairs, owner, chance_top = [], [], []
    for o, ob in enumerate(objects):
        for t in range(len(catalog.TASKS)):
            if not (ob["zeta"][:, t] >= 0).any():
                continue
            relevant = (ob["zeta"][:, t] == 1) & (ob["outcome"] == GRASP)
            pairs.append(
                [top_precision(ob["pred"][p][0][:, t], ob["pred"][p][1], relevant, min_candidates) for p in names]
            )
            owner.append(o)
            chance_top.append(float(relevant.mean()))
    pairs_a, owner_a = np.asarray(pairs, dtype=np.float64).reshape(-1, len(names)), np.asarray(owner, dtype=np.int64)

    def stat(w):
        return [
            [_weighted(rho[:, p], w) for p in range(len(names))],
            [_weighted(pairs_a[:, p], w[owner_a]) if len(owner_a) else None for p in range(len(names))],
        ]

    point = stat(np.ones(len(objects)))
    (r_ci, r_diff), (t_ci, t_diff) = _bootstrap_groups(len(objects), stat, ev)
    return {
        "spearman_xi2": _comparison(names, point[0], r_ci, r_diff, True),
        f"top{TOP}_precision": {
            **_comparison(names, point[1], t_ci, t_diff, True),
            "chance": float(np.mean(chance_top)) if chance_top else None,
            "pairs": len(pairs),
        },
    }


RANK_RULES = ("xi2", "zeta_xi2")  # the planner's orders (bakgrasp.planner.ranking): the paper's, and ζ̂ · ξ̂2


def rule_top(xi_hat: np.ndarray, zeta_hat: np.ndarray, outcome: np.ndarray, rule: str, min_candidates: int):
    """The planner's top 10 of one object's grasps for one task under ``rule``, the candidates checked as the
    planner checks them on a full mesh (the kinematic approach: both pads on the object, no collision)."""
    keep, clear = outcome == GRASP, outcome != OUTCOMES.index("collision")
    if rule == "xi2":
        return top_k(xi_hat, candidate_set(keep, clear, zeta_hat, min_candidates), TOP)
    return product_top(xi_hat, zeta_hat, checked(keep, clear), TOP)


def task_ranking(objects: list[dict], ev, min_candidates: int, predictor: str = "network") -> dict:
    """How task-aware the planner's top 10 is, per rule (:data:`RANK_RULES`): per task the share of the top
    10 on parts suitable for it (ζ_t = 1, the simulation's part labels) with its 95 % interval over objects
    and the chance level (the share among the checked candidates), and the mean share of an object's top 10
    that two of its tasks have in common (1: the order ignores the task)."""
    shares: dict[tuple[str, int], list[tuple[int, float]]] = {}
    overlap: dict[str, list[tuple[int, float]]] = {r: [] for r in RANK_RULES}
    chance_t: dict[int, list[float]] = {}
    for o, ob in enumerate(objects):
        z_hat, xi_hat = ob["pred"][predictor]
        tasks = [t for t in range(len(catalog.TASKS)) if (ob["zeta"][:, t] >= 0).any()]
        kept = ob["outcome"] == GRASP
        for rule in RANK_RULES:
            tops = {t: rule_top(xi_hat, z_hat[:, t], ob["outcome"], rule, min_candidates) for t in tasks}
            for t, top in tops.items():
                shares.setdefault((rule, t), []).append((o, float((ob["zeta"][top, t] == 1).mean())))
            pairs = [(a, b) for i, a in enumerate(tasks) for b in tasks[i + 1 :]]
            if pairs:
                common = [len(np.intersect1d(tops[a], tops[b])) / TOP for a, b in pairs]
                overlap[rule].append((o, float(np.mean(common))))
        for t in tasks:
            chance_t.setdefault(t, []).append(float((ob["zeta"][kept, t] == 1).mean()) if kept.any() else np.nan)

    def summary(rows: list[tuple[int, float]]) -> dict:
        owner = np.array([o for o, _ in rows], dtype=np.int64)
        v = np.array([x for _, x in rows], dtype=np.float64)
        ci = bootstrap_ci(np.arange(len(objects)), lambda w: _weighted(v, w[owner]), ev.bootstrap, ev.seed)
        return {"mean": _weighted(v, np.ones(len(v))), "ci95": ci, "objects": len(rows)}

    out: dict[str, Any] = {"suitable_top10": {}, "overlap_top10": {}}
    for t, name in enumerate(catalog.TASKS):
        if t not in chance_t:
            continue
        out["suitable_top10"][name] = {
            **{rule: summary(shares[(rule, t)]) for rule in RANK_RULES},
            "chance": float(np.nanmean(chance_t[t])),
        }
    for rule in RANK_RULES:
        out["overlap_top10"][rule] = summary(overlap[rule]) if overlap[rule] else None
    return out


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(stats.spearmanr(a, b).statistic)


def error_breakdown(objects: list[dict], names: list[str]) -> dict:
    """Each predictor's RMSE of ξ1–ξ3 over the pooled test grasps, by the grasp's simulated outcome and by
    its standoff: where the error comes from (docs/model.md's diagnosis)."""
    outcome = np.concatenate([ob["outcome"] for ob in objects])
    standoff = np.concatenate([ob["standoff"] for ob in objects])
    xi = np.concatenate([ob["xi"] for ob in objects])
    pred = {p: np.concatenate([ob["pred"][p][1] for ob in objects]) for p in names}

    def rows(mask: np.ndarray) -> dict:
        return {
            "grasps": int(mask.sum()),
            **{p: np.sqrt(((pred[p][mask] - xi[mask]) ** 2).mean(axis=0)).tolist() for p in names},
        }

    return {
        "by_outcome": {OUTCOMES[int(c)]: rows(outcome == c) for c in np.unique(outcome)},
        "by_standoff": {f"{d:.3f}": rows(np.isclose(standoff, d)) for d in np.unique(np.round(standoff, 6))},
    }
