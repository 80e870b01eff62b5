"""What ``dvc metrics show/diff`` compares: per stage a small file of the science, ``reports/metrics/<stage>.json``.

A stage's full report (``reports/<stage>.json``, ``reports/bo/summary.json``, …) keeps everything — timings,
throughput, counts of reused and recomputed work, raw traces — for people and the README; the metrics file
keeps only numbers that the same seed reproduces exactly, rounded to 4 decimals, so that ``dvc metrics diff``
after a rerun with the same seed is empty and a diff between experiments shows what changed in the results.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from ..io import write_json

WORK_KEYS = (
    "seconds",
    "seconds_per_object",
    "voxel_seconds_per_object",
    "grasps_per_s_per_core",
    "reused",
    "simulated",
    "train_samples_per_s",
    "device",
    "fallbacks",
)  # never in a metrics file


def _round(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {k: _round(x) for k, x in v.items() if x is not None}
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return round(v, 4)
    return v


def write_metrics(reports: str | Path, stage: str, metrics: Mapping[str, Any]) -> Path:
    """Write ``reports/metrics/<stage>.json`` (nested dicts of numbers; ``None`` values dropped)."""
    bad = sorted(_work_keys(metrics))
    if bad:
        raise ValueError(f"metrics of {stage}: {bad} are timings or counts of work done, not results")
    path = Path(reports) / "metrics" / f"{stage}.json"
    write_json(path, _round(metrics))
    return path


def _work_keys(m: Mapping[str, Any], prefix: str = "") -> set[str]:
    out = set()
    for k, v in m.items():
        if k in WORK_KEYS:
            out.add(prefix + k)
        if isinstance(v, Mapping):
            out |= _work_keys(v, f"{prefix}{k}.")
    return out


# Each stage's headline only (``dvc exp show`` gets a column per metric): per-category counts and per-task
# figures stay in the stage reports (reports/ingest.json, reports/synthetic_eval.json).


def ingest_metrics(r: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "objects": r["objects"],
        "skipped": len(r["skipped"]),
        "repaired": len(r["repaired"]),
        "labelled": r["labelled"],
    }


def simulate_metrics(r: Mapping[str, Any]) -> dict[str, Any]:
    total = max(sum(r["outcomes"].values()), 1)
    return {
        "objects": r["objects"],
        "grasps": r["grasps"],
        "failed": len(r["failed"]),
        "outcome_fraction": {k: v / total for k, v in r["outcomes"].items()},
    }


def shard_metrics(r: Mapping[str, Any]) -> dict[str, Any]:
    return {"objects": r["objects"], "grasps": r["grasps"]}


def train_metrics(r: Mapping[str, Any]) -> dict[str, Any]:
    final = r.get("final") or {}
    return {
        "best_epoch": r["best_epoch"],
        "best_val_loss": r["best_val_loss"],
        "epochs": r["epochs"],
        "final": {k: final[k] for k in ("train_loss", "val_loss", "val_zeta_accuracy") if k in final},
        "validation": dict(r.get("validation") or {}),
    }


def evaluate_metrics(r: Mapping[str, Any]) -> dict[str, Any]:
    task = {
        t: {"maxF1": v.get("maxF1"), "AP": v.get("MAP")}
        for t, v in r["task"].items()
        if isinstance(v, Mapping) and t in ("overall", "mean")
    }
    stab = {x: {"RMSE": s.get("RMSE")} for x, s in r["stability"].items()}
    return {"task": task, "stability": stab}


def bo_metrics(summary: Mapping[str, Any], names: list[str]) -> dict[str, Any]:
    """Per benchmark and method the mean final regret (best cost found minus the optimum)."""
    return {b: {m: v["final_mean"] for m, v in summary[b].items()} for b in names if b in summary}


def emulate_metrics(s: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "success": {m: v["success"] for m, v in s["methods"].items()},
        "vs_topk": {m: v["vs_topk"]["diff"] for m, v in s["methods"].items() if "vs_topk" in v},
    }
