"""The ``simulate`` stage: every ingested object's 4,500-grasp table, in parallel, resumable.

Work unit = one object.  A worker process keeps one PyBullet client for all its objects.  Each grasp table
(``data/grasps/<object_id>.npz``, contract in :mod:`bakgrasp.sim.simulate`) is written atomically with
the hashes of what made it (``settings_hash``: grasp, sim and gripper params and the simulation code;
``object_hash``: the object file's own); a rerun skips every table that is valid for the current params,
so a killed run resumes where it stopped (``persist: true`` in dvc.yaml keeps DVC from deleting them
first).  A table with NaN/inf or ξ outside [0, 1] is never written.  An object that fails is recorded
under ``failed`` with the reason and its table from any earlier run is removed; the others go on, and the
stage exits non-zero when more than ``sim.max_failed_fraction`` of the objects failed.
``data/grasps/manifest.json`` lists the tables of the run with their hashes: what shard reads.

Report ``reports/simulate.json`` = ``{objects, grasps, grasps_per_object, seconds, grasps_per_s_per_core,
outcomes{code: n}, simulated, reused, failed[{object_id, reason}]}``; figures in ``reports/simulate/``.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..config import settings
from ..errors import MissingInput, StageFailed
from ..io import prune, read_json, require_finite, write_json, write_npz
from ..objects.store import ObjectRecord
from ..parallel import make_executor, run_map
from ..sim.figures import render_figures
from ..sim.kinematic import OUTCOMES
from ..sim.simulate import simulate_object
from ..sim.world import world
from .metrics import simulate_metrics, write_metrics
from .stage import code_fingerprint, provenance, section_hash
from .tracking import stage_run

log = logging.getLogger(__name__)
PARAMS = ("grasp", "sim", "gripper", "paths")
MANIFEST = "manifest.json"  # data/grasps/manifest.json: the tables of this run and the settings that made them


def settings_hash(cfg: Any) -> str:
    """What makes every table of a run alike: the grasp grid, the sim and gripper settings and the simulation code."""
    code = code_fingerprint(
        *(f"sim/{m}.py" for m in ("simulate", "kinematic", "gripper", "metrics", "world", "sweep")),
        "grasp.py",
        "catalog.py",
    )  # what shapes a table
    return section_hash(cfg, ("grasp", "sim", "gripper"), extra=[code])


def stored_hashes(path: Path) -> tuple[str, str] | None:
    """(settings hash, object hash) of a grasp table on disk, or None if it is missing or unreadable."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["settings_hash"]), str(z["object_hash"])
    except Exception:  # noqa: BLE001 — missing, truncated, foreign: make it again
        return None


def object_hash(path: Path) -> str | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["params_hash"])
    except Exception:  # noqa: BLE001
        return None


def check_table(table: dict[str, np.ndarray], where: str) -> None:
    """Refuse a grasp table whose numbers are not finite or out of range (before it is written)."""
    require_finite(f"{where}: x", table["x"])
    require_finite(f"{where}: xi", table["xi"], 0.0, 1.0)
    require_finite(f"{where}: q", table["q"])


def simulate_unit(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: one object → its grasp table file; returns a summary (or the failure reason)."""
    t0 = time.perf_counter()
    try:
        rec = ObjectRecord.load(job["object_path"])
        table = simulate_object(rec, job["gripper"], job["settings"], job["space"], world())
        check_table(table, job["object_id"])
    except Exception as exc:  # noqa: BLE001 — one bad object must not stop the others
        return {"object_id": job["object_id"], "failed": f"{type(exc).__name__}: {exc}"}
    write_npz(
        job["out"],
        settings_hash=np.asarray(job["settings_hash"]),
        object_hash=np.asarray(job["object_hash"]),
        object_id=np.asarray(job["object_id"]),
        category=np.asarray(rec.category),
        **table,
    )
    counts = np.bincount(table["outcome"], minlength=len(OUTCOMES))
    return {
        "object_id": job["object_id"],
        "grasps": int(len(table["x"])),
        "seconds": time.perf_counter() - t0,
        "outcomes": counts.tolist(),
    }


def run_simulate(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    t0 = time.perf_counter()
    objects_dir = Path(cfg.paths.data) / "objects"
    out_dir = Path(cfg.paths.data) / "grasps"
    reports = Path(cfg.paths.reports)
    with stage_run("simulate", cfg, PARAMS) as run:
        manifest_path = objects_dir / "manifest.json"
        if not manifest_path.is_file():
            raise MissingInput(f"{manifest_path}: no object manifest — run the ingest stage first")
        entries = read_json(manifest_path)["objects"]
        want = settings_hash(cfg)
        out_dir.mkdir(parents=True, exist_ok=True)
        jobs, reused, failed, obj_hashes = [], [], [], {}
        for e in entries:
            obj_path = objects_dir / e["file"]
            obj_hash = obj_hashes[e["object_id"]] = object_hash(obj_path)
            if obj_hash is None or obj_hash != e.get("params_hash", obj_hash):
                why = "unreadable object file" if obj_hash is None else "made by another ingest run than the manifest's"
                failed.append({"object_id": e["object_id"], "reason": f"{obj_path}: {why}"})
                continue
            out = out_dir / f"{e['object_id']}.npz"
            if stored_hashes(out) == (want, obj_hash):
                reused.append(e["object_id"])
                continue
            jobs.append(
                {
                    "object_id": e["object_id"],
                    "object_path": str(obj_path),
                    "out": str(out),
                    "settings_hash": want,
                    "object_hash": obj_hash,
                    "gripper": cfg.gripper,
                    "settings": cfg.sim,
                    "space": cfg.grasp,
                }
            )
        if reused:
            log.info("simulate: reusing %d grasp tables made with the same params", len(reused))
        results = run_map(make_executor(cfg), simulate_unit, jobs, desc="simulate") if jobs else []
        failed += [{"object_id": r["object_id"], "reason": r["failed"]} for r in results if "failed" in r]
        bad = {f["object_id"] for f in failed}
        for f in failed:
            log.warning("simulate: %s failed: %s", f["object_id"], f["reason"])
        # a failed object's table from an earlier run (other settings) must not reach shard
        prune(out_dir, {f"{e['object_id']}.npz" for e in entries if e["object_id"] not in bad})
        done = [r for r in results if "failed" not in r]
        outcomes = np.zeros(len(OUTCOMES), dtype=np.int64)
        tables = []
        for e in entries:
            path = out_dir / f"{e['object_id']}.npz"
            if e["object_id"] not in bad and path.is_file():
                with np.load(path, allow_pickle=False) as z:
                    oc = z["outcome"]
                outcomes += np.bincount(oc, minlength=len(OUTCOMES))
                tables.append(
                    {
                        "object_id": e["object_id"],
                        "file": path.name,
                        "grasps": int(len(oc)),
                        "object_hash": obj_hashes[e["object_id"]],
                    }
                )
        write_json(
            out_dir / MANIFEST,
            {
                "settings_hash": want,
                "grasps_per_object": cfg.grasp.grasps_per_object,
                "tables": tables,
                "failed": failed,
            },
        )
        busy = sum(r["seconds"] for r in done)
        sim_grasps = sum(r["grasps"] for r in done)
        report = {
            "objects": len(tables),
            "grasps": int(outcomes.sum()),
            "grasps_per_object": cfg.grasp.grasps_per_object,
            "seconds": round(time.perf_counter() - t0, 3),
            "grasps_per_s_per_core": round(sim_grasps / busy, 1) if busy > 0 else None,
            "outcomes": {name: int(outcomes[i]) for i, name in enumerate(OUTCOMES)},
            "simulated": len(done),
            "reused": len(reused),
            "failed": failed,
            "provenance": provenance(cfg, PARAMS, {"sim.seed": cfg.sim.seed}, "float64"),
        }
        write_json(reports / "simulate.json", report)
        write_metrics(reports, "simulate", simulate_metrics(report))
        if tables:
            render_figures(
                [out_dir / t["file"] for t in tables],
                objects_dir,
                reports / "simulate",
                n_objects=cfg.sim.figures.objects,
            )
        run.log_metrics({k: v for k, v in report.items() if isinstance(v, (int, float)) and v is not None})
        run.log_metrics({f"outcome.{k}": v for k, v in report["outcomes"].items()})
        run.log_artifact(reports / "simulate.json")
        total = max(report["grasps"], 1)
        log.info(
            "simulate: %d objects, %d grasps (%s), %d failed",
            report["objects"],
            report["grasps"],
            ", ".join(f"{k} {100 * v / total:.1f} %" for k, v in report["outcomes"].items()),
            len(failed),
        )
        run.log_artifact(reports / "simulate", "simulate")
        if entries and (not tables or len(failed) > cfg.sim.max_failed_fraction * len(entries)):
            raise StageFailed(
                f"simulate: {len(failed)} of {len(entries)} objects failed (sim.max_failed_fraction="
                f"{cfg.sim.max_failed_fraction:g}); first: {failed[0]['object_id']}: {failed[0]['reason']}"
                f" — all in {reports / 'simulate.json'}; the {len(tables)} tables made are kept"
            )
    return report
