"""The ``simulate`` stage: every ingested object's 4,500-grasp table, in parallel, resumable.

Work unit = one object.  A worker process keeps one PyBullet client for all its objects.  Each grasp table
(``data/grasps/<object_id>.npz``, contract in :mod:`bakgrasp.sim.simulate`) is written atomically with a
hash of what made it (sim and gripper params, the object file's own hash, the simulation code); a rerun
skips every table that is valid for the current params, so a killed run resumes where it stopped
(``persist: true`` in dvc.yaml keeps DVC from deleting them first).  An object PyBullet cannot handle
is recorded under ``failed`` with the reason; the others go on.

Report ``reports/simulate.json`` = ``{objects, grasps, grasps_per_object, seconds, grasps_per_s_per_core,
outcomes{code: n}, simulated, reused, failed[{object_id, reason}]}``; figures in ``reports/simulate/``.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..config import code_fingerprint, section_hash
from ..io import prune, read_json, write_json, write_npz
from ..objects.store import ObjectRecord
from ..parallel import make_executor, run_map
from ..tracking import stage_run
from .gripper import GripperSpec
from .kinematic import OUTCOMES
from .simulate import SimSettings, simulate_object

log = logging.getLogger(__name__)
PARAMS = ("seed", "sim", "gripper", "paths")


def sim_settings(cfg: DictConfig) -> SimSettings:
    s = cfg.sim
    return SimSettings(points=int(s.points), rolls=tuple(float(r) for r in s.rolls),
                       standoffs=tuple(float(d) for d in s.standoffs), seed=int(s.seed),
                       pad_grid=(int(s.pad_grid[0]), int(s.pad_grid[1])), block_tol=float(s.block_tol),
                       patch_tol=float(s.patch_tol), label_samples=int(s.label_samples))


def table_hash(cfg: DictConfig, object_hash: str) -> str:
    code = code_fingerprint(*(f"sim/{m}.py" for m in ("simulate", "kinematic", "grasps", "gripper", "metrics",
                                                      "world", "sweep")), "catalog.py")  # what shapes a table
    return section_hash(cfg, ("sim", "gripper"), extra=[object_hash, code])


def stored_hash(path: Path) -> str | None:
    """The params hash of a grasp table on disk, or None if it is missing or unreadable."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["params_hash"])
    except Exception:  # noqa: BLE001 — missing, truncated, foreign: make it again
        return None


def simulate_unit(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: one object → its grasp table file; returns a summary (or the failure reason)."""
    from .world import world

    t0 = time.perf_counter()
    try:
        rec = ObjectRecord.load(job["object_path"])
        table = simulate_object(rec, GripperSpec(**job["gripper"]), SimSettings(**job["settings"]), world())
    except Exception as exc:  # noqa: BLE001 — one bad object must not stop the others
        return {"object_id": job["object_id"], "failed": f"{type(exc).__name__}: {exc}"}
    write_npz(job["out"], params_hash=np.asarray(job["hash"]), object_id=np.asarray(job["object_id"]),
              category=np.asarray(rec.category), **table)
    counts = np.bincount(table["outcome"], minlength=len(OUTCOMES))
    return {"object_id": job["object_id"], "grasps": int(len(table["x"])), "seconds": time.perf_counter() - t0,
            "outcomes": counts.tolist()}


def run_simulate(cfg: DictConfig) -> dict[str, Any]:
    t0 = time.perf_counter()
    objects_dir = Path(cfg.paths.data) / "objects"
    out_dir = Path(cfg.paths.data) / "grasps"
    reports = Path(cfg.paths.reports)
    manifest_path = objects_dir / "manifest.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(f"{manifest_path}: no object manifest — run the ingest stage first")
    entries = read_json(manifest_path)["objects"]
    spec = GripperSpec.from_config(cfg.gripper)
    st = sim_settings(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs, reused, unreadable = [], [], []
    for e in entries:
        obj_path = objects_dir / e["file"]
        obj_hash = stored_hash(obj_path)
        if obj_hash is None:
            unreadable.append({"object_id": e["object_id"], "reason": f"{obj_path}: unreadable object file"})
            continue
        h = table_hash(cfg, obj_hash)
        out = out_dir / f"{e['object_id']}.npz"
        if stored_hash(out) == h:
            reused.append(e["object_id"])
            continue
        jobs.append({"object_id": e["object_id"], "object_path": str(obj_path), "out": str(out), "hash": h,
                     "gripper": spec.__dict__.copy(), "settings": st.__dict__.copy()})
    if reused:
        log.info("simulate: reusing %d grasp tables made with the same params", len(reused))
    with stage_run("simulate", cfg, PARAMS) as run:
        results = run_map(make_executor(cfg), simulate_unit, jobs, desc="simulate") if jobs else []
        failed = unreadable + [{"object_id": r["object_id"], "reason": r["failed"]} for r in results if "failed" in r]
        for f in failed:
            log.warning("simulate: %s failed: %s", f["object_id"], f["reason"])
        prune(out_dir, {f"{e['object_id']}.npz" for e in entries})
        done = [r for r in results if "failed" not in r]
        outcomes = np.zeros(len(OUTCOMES), dtype=np.int64)
        grasps_per_object = 0
        tables = []
        for e in entries:
            path = out_dir / f"{e['object_id']}.npz"
            if path.is_file() and e["object_id"] not in {f["object_id"] for f in failed}:
                with np.load(path, allow_pickle=False) as z:
                    oc = z["outcome"]
                outcomes += np.bincount(oc, minlength=len(OUTCOMES))
                grasps_per_object = max(grasps_per_object, len(oc))
                tables.append(path)
        busy = sum(r["seconds"] for r in done)
        sim_grasps = sum(r["grasps"] for r in done)
        report = {
            "objects": len(tables),
            "grasps": int(outcomes.sum()),
            "grasps_per_object": int(grasps_per_object),
            "seconds": round(time.perf_counter() - t0, 3),
            "grasps_per_s_per_core": round(sim_grasps / busy, 1) if busy > 0 else None,
            "outcomes": {name: int(outcomes[i]) for i, name in enumerate(OUTCOMES)},
            "simulated": len(done),
            "reused": len(reused),
            "failed": failed,
        }
        write_json(reports / "simulate.json", report)
        if tables:
            from .figures import render_figures

            render_figures(tables, objects_dir, reports / "simulate",
                           n_objects=int(OmegaConf.select(cfg, "sim.figures.objects", default=4)))
        run.log_metrics({k: v for k, v in report.items() if isinstance(v, (int, float)) and v is not None})
        run.log_metrics({f"outcome.{k}": v for k, v in report["outcomes"].items()})
        run.log_artifact(reports / "simulate.json")
        run.log_artifact(reports / "simulate", "simulate")
    if entries and not tables:
        raise SystemExit(f"simulate: no object could be simulated ({len(failed)} failed); see {reports / 'simulate.json'}")
    return report
