"""The ``evaluate`` stage: the test split scored by the network and the baselines (maxF1, MAP, RMSE, P@k with
intervals, the paper's numbers beside them), on the simulated views or on perceived ones; reports, figures, MLflow."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from .. import catalog, paper
from ..config import settings
from ..errors import MissingInput, StaleInput
from ..grasp import Grasps
from ..io import atomic_open, require_finite, write_json
from ..learn.baselines import novelty
from ..learn.dataset import Shards
from ..learn.evaluate import (
    compare_ranking,
    compare_stability,
    compare_tasks,
    error_breakdown,
    score_object,
    task_metrics,
    task_ranking,
)
from ..learn.figures import objects_figure, pr_figure
from ..learn.perceived import perceived_object
from ..learn.transfer import Baselines
from ..model import load_model, machine_info, model_space, pick_device
from ..objects.store import ObjectRecord
from ..progress import progress
from ..sim.world import world
from .metrics import evaluate_metrics, write_metrics
from .plotdata import write_pr
from .stage import provenance
from .tracking import stage_run

log = logging.getLogger(__name__)

PARAMS = ("evaluate", "perception", "emulate.camera", "gripper", "sim.label_samples", "planner.min_candidates", "paths")


PAPER = {"task": paper.TASK, "stability": paper.XI}


def eval_provenance(cfg: Any, device) -> dict[str, Any]:
    """The report's provenance: the keys the stage reads, its seed, scoring's precision (TOGCNN.score)."""
    return provenance(cfg, PARAMS, {"evaluate.seed": cfg.evaluate.seed}, machine_info(device, "auto")["precision"])


def run_evaluate(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    with stage_run("evaluate", cfg, PARAMS) as run:
        if Path(cfg.paths.model).is_file():  # missing: evaluate() says so
            run.link_model(Path(cfg.paths.model), cfg)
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


def evaluate_perceived(
    cfg: Any, data: Path, reports: Path, model, space, shards: Shards, test: list[int], device
) -> dict[str, Any]:
    """The perceived test set (:mod:`.perceived`): the test objects seen once by the emulate camera."""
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
        "provenance": eval_provenance(cfg, device),
    }  # scoring's precision (TOGCNN.score)
    write_json(reports / "synthetic_eval.json", result)
    write_table(reports / "synthetic_eval.md", result, ev.precision_at)

    write_pr(reports, curves)
    pr_figure(
        curves,
        reports / "eval" / "pr_curves.png",
        f"perceived views, {result['protocol']}, {result['perceived']['objects']} objects",
    )
    return result


def evaluate(cfg: Any, data: Path, reports: Path) -> dict[str, Any]:
    device = pick_device(cfg.evaluate.device)
    model_file = Path(cfg.paths.model)
    model, meta = load_model(model_file, device)
    d_scale = model_space(meta, model_file).d_scale
    shards = Shards(data / "shards")
    if meta.get("shards_hash") not in (None, shards.index["params_hash"]):
        raise StaleInput(
            f"{model_file} was trained on other shards than {shards.folder} "
            f"({meta['shards_hash']} vs {shards.index['params_hash']}): run the train stage again"
        )
    test = shards.split(cfg.evaluate.split)
    if not test:
        raise MissingInput(f"no objects in the {cfg.evaluate.split!r} split of {shards.folder}")
    if cfg.evaluate.views == "perceived":
        return evaluate_perceived(cfg, data, reports, model, model_space(meta, model_file), shards, test, device)
    train, val = shards.split("train"), shards.split("val")
    k, ev = cfg.evaluate.precision_at, cfg.evaluate
    base = Baselines(shards, train, val, test, d_scale, ev.seed)
    names = ["network", *Baselines.NAMES]
    objects, scored = [], []
    for i in progress(test, desc="evaluate", unit="obj", mininterval=1.0):
        xi_hat, z_hat = score_object(model, shards, i, device, d_scale)
        require_finite(
            f"predictions of {model_file} on {shards.objects[i]['object_id']}",
            np.concatenate([xi_hat, z_hat], axis=1),
        )
        rows = shards.rows(i)
        objects.append(
            {
                "zeta": np.asarray(shards.zeta[rows]),
                "xi": np.asarray(shards.xi[rows]),
                "outcome": np.asarray(shards.outcome[rows]),
                "standoff": Grasps.from_array(np.asarray(shards.x[rows])).standoff,
                "pred": {"network": (z_hat, xi_hat), **base.predict(i)},
            }
        )
        scored.append((i, xi_hat, z_hat))
    task, curves = compare_tasks(objects, names, ev)
    stability = compare_stability(objects, names, ev, k)
    ranking = compare_ranking(objects, names, ev, cfg.planner.min_candidates)
    diagnosis = error_breakdown(objects, names)
    nearest = np.array([base.nearest(i) for i in test])
    result = {
        "task": task,
        "stability": stability,
        "ranking": ranking,
        "task_ranking": task_ranking(objects, ev, cfg.planner.min_candidates),  # the planner's orders, #32
        "diagnosis": diagnosis,
        "baselines": {"chosen_on": "validation split", **base.choice},
        "protocol": shards.index.get("protocol", "objects"),
        "novelty": novelty(nearest, [shards.objects[i]["category"] for i in test]),
        "test": {
            "objects": len(test),
            "grasps": int(sum(len(o["xi"]) for o in objects)),
            "categories": sorted({shards.objects[i]["category"] for i in test}),
        },
        "bootstrap": {"resamples": ev.bootstrap, "level": 0.95, "method": "percentile, over test objects"},
        "machine": machine_info(device, "auto"),
        "provenance": eval_provenance(cfg, device),
    }  # scoring's precision (TOGCNN.score)
    write_json(reports / "synthetic_eval.json", result)
    write_table(reports / "synthetic_eval.md", result, k)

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
    lines += compare_table(r)
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


BASELINE_NAMES = {
    "nearest": "nearest transfer",
    "grasp_knn": "soft k-NN transfer",
    "local_knn": "local-geometry k-NN",
}


def comparisons(r: dict[str, Any]) -> list[tuple[str, dict]]:
    """(row label, comparison) of every metric the network is judged on, in the report's order."""
    task = {t: v for t, v in r["task"].items() if "compare" in v}
    rows = [(f"{t} maxF1", task[t]["compare"]["maxF1"]) for t in (*catalog.TASKS, "overall") if t in task]
    if "overall" in task:
        rows.append(("overall MAP", task["overall"]["compare"]["MAP"]))
    rows += [(f"ξ{x[-1]} RMSE", v["compare"]["RMSE"]) for x, v in r["stability"].items() if "compare" in v]
    for key, label in (("spearman_xi2", "Spearman ξ̂2–ξ2"), ("top10_precision", "top-10 precision")):
        if key in r.get("ranking", {}):
            rows.append((label, r["ranking"][key]))
    return rows


def compare_table(r: dict[str, Any]) -> list[str]:
    """The network against every baseline, one metric a row: values with 95 % intervals, the best baseline
    on the test objects, the paired difference to it and the verdict against all of them."""
    rows = comparisons(r)
    if not rows:
        return []
    names = list(rows[0][1]["values"])
    out = [
        "",
        "## The network against the baselines",
        "",
        "Baselines (k and m chosen on the validation split, `baselines` in the JSON): "
        + "; ".join(f"{n} = {BASELINE_NAMES[n]}" for n in names[1:])
        + ". Verdict: *ahead* when the paired 95 % interval of network − baseline lies on the better side of 0 "
        "for every baseline, *behind* when it lies on the worse side for some baseline.",
        "",
        "| metric | " + " | ".join(names) + " | network − best baseline | verdict |",
        "|---|" + "---|" * (len(names) + 2),
    ]
    for label, c in rows:
        vals = [f"{_f(c['values'][n]['value'])} {_ci(c['values'][n]['ci95'])}" for n in names]
        best = c["best_baseline"]
        diff = _ci(c["diff_ci95"].get(best)) if best else ""
        out.append(f"| {label} | " + " | ".join(vals) + f" | {best or '–'} {diff} | {c['verdict']} |")
    return out


def _ci(v) -> str:
    return "" if not v else f"[{v[0]:.3f}, {v[1]:.3f}]"


def _f(v: float | None) -> str:
    return "–" if v is None else f"{v:.3f}"
