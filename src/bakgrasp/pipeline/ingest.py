"""The ``ingest`` stage: meshes → aligned, scaled, part-labelled objects with 50³ voxels.

Outputs (all written atomically):

* ``data/objects/<object_id>.npz`` — one per object (contract in :mod:`bakgrasp.objects.store`);
* ``data/objects/manifest.json`` — the objects in order, with category, variant, faces and extent;
* ``reports/ingest.json`` — ``{objects, categories{name: n}, skipped[{path, reason}], repaired[...], ...}``;
* ``reports/ingest/gallery.png`` — objects coloured by part, for a person to look at.

Inputs: the procedural library, or the mesh files of ``objects.root`` as :func:`scan_sources` finds them
(symbolic links resolved; loops, links outside the root, hidden entries, FIFOs and second copies of a
file listed under ``skipped``), each with a content hash.  The ``sources`` stage writes that list to
``data/sources.json`` on every ``dvc repro`` (``always_changed``), so DVC reruns ingest exactly when a
mesh was added, removed or edited.

Resumable: an object file whose ``params_hash`` matches the current config and input is reused, so an
interrupted run continues where it stopped; files of objects no longer asked for are removed.  A bad
mesh never stops the other objects: it lands in ``skipped`` with the reason; the stage exits non-zero
when no object could be made or more than ``objects.max_failed_fraction`` of the inputs were skipped
(everything made is kept).  Each repaired mesh lists its repairs under ``repaired``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import catalog
from ..config import settings
from ..errors import StageFailed
from ..io import prune, read_json, write_json
from ..objects.gallery import render_gallery
from ..objects.ingest import BuildSettings, build_object, unit_hash
from ..objects.prepare import MeshError
from ..objects.sources import Unit, list_units
from ..objects.store import ObjectRecord
from ..parallel import make_executor, run_map
from .metrics import ingest_metrics, write_metrics
from .stage import code_fingerprint, provenance, section_hash
from .tracking import stage_run

log = logging.getLogger(__name__)

PARAMS = ("objects", "voxel", "ingest", "paths")  # the keys the stage reads: dvc.yaml declares exactly these


SOURCES_PARAMS = ("objects", "paths")


SOURCES = "sources.json"  # data/sources.json: what the sources stage found (DVC watches its content)


HASHES = ".source_hashes.json"  # data/: content hashes by (path, size, mtime), so unchanged files are not re-read


def build_hash(objects: Any, voxel: Any) -> str:
    """What makes one object's file: the object and voxel settings except the counts, and the code."""
    o = {k: v for k, v in objects.to_dict().items() if k not in COUNT_KEYS}
    code = code_fingerprint(
        *(f"objects/{m}.py" for m in ("generators", "builder", "prepare", "voxels", "sources", "store", "ingest")),
        "catalog.py",
    )  # not the gallery
    blob = json.dumps([voxel.to_dict(), o, code], sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


COUNT_KEYS = ("categories", "per_category", "total", "max_failed_fraction")  # which objects, not what each is


def make_object(job: tuple[dict, BuildSettings]) -> dict[str, Any]:
    """Worker: one unit → an object file; returns ``{"ok": entry}`` or ``{"skip": {path, reason}}``."""
    unit_d, st = job
    unit = Unit(**unit_d)
    out = Path(st.out_dir) / f"{unit.object_id}.npz"
    where = unit.path or f"procedural:{unit.object_id}"
    t0 = time.perf_counter()
    try:
        rec, t_vox = build_object(unit, st)
    except MeshError as exc:
        return {"skip": {"path": where, "reason": str(exc)}}
    except Exception as exc:  # noqa: BLE001 — a bug or an exotic file must not stop the other objects
        return {"skip": {"path": where, "reason": f"unexpected {type(exc).__name__}: {exc}"}}
    rec.save(out)
    return {"ok": _entry(rec, out), "seconds": time.perf_counter() - t0, "voxel_seconds": t_vox}


def _entry(rec: ObjectRecord, path: Path) -> dict[str, Any]:
    return dict(
        object_id=rec.object_id,
        file=path.name,
        category=rec.category,
        variant=rec.variant,
        source=rec.source,
        source_path=rec.source_path,
        faces=int(len(rec.faces)),
        extent_m=[round(float(x), 5) for x in rec.extents],
        volume_m3=float(rec.volume),
        labelled=rec.labelled,
        occupied_voxels=int(rec.voxels.sum()),
        repairs=list(rec.repairs),
        params_hash=rec.params_hash,
    )


def _reusable(path: Path, want_hash: str) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        rec = ObjectRecord.load(path)
    except ValueError:
        return None  # corrupt or from another version: make it again
    return _entry(rec, path) if rec.params_hash == want_hash else None


def sources_hash(cfg: Any) -> str:
    """What the list of inputs depends on: the objects section and the top-level seed."""
    return section_hash(cfg, ("seed", "objects"))


def scan_sources(cfg: Any) -> dict[str, Any]:
    """The inputs ``cfg.objects`` asks for, with content hashes, and what was passed over with the reason.

    The hashes of files whose size and modification time are unchanged come from ``data/.source_hashes.json``
    (kept beside, not inside, the DVC-watched list: touching a file does not change the list)."""
    cfg = settings(cfg)
    cache_path = Path(cfg.paths.data) / HASHES
    previous: dict[str, str] = {}
    with contextlib.suppress(Exception):
        previous = dict(read_json(cache_path)) if cache_path.is_file() else {}
    used: dict[str, str] = {}
    units, skipped = list_units(cfg.objects, previous, used)
    if used != previous:  # only the current files' entries are kept
        write_json(cache_path, used)
    return {
        "sources_hash": sources_hash(cfg),
        "source": cfg.objects.source,
        "root": str(Path(cfg.objects.root).expanduser().resolve()) if getattr(cfg.objects, "root", None) else None,
        "units": [u.to_dict() for u in units],
        "skipped": [dict(path=s.path, reason=s.reason) for s in skipped],
    }


def run_sources(cfg: Any) -> dict[str, Any]:
    """The ``sources`` stage: write ``data/sources.json`` (rewritten only when its content changes), so DVC
    sees a dataset folder's added, removed or edited meshes (the stage is ``always_changed``)."""
    cfg = settings(cfg)
    found = scan_sources(cfg)
    path = Path(cfg.paths.data) / SOURCES
    old = None
    with contextlib.suppress(Exception):
        old = read_json(path)
    if old != found:
        write_json(path, found)
    log.info("sources: %d inputs, %d passed over (%s)", len(found["units"]), len(found["skipped"]), path)
    return found


def _inputs(cfg: Any) -> tuple[list[Unit], list[dict]]:
    """The inputs, scanned afresh (the sources stage's hashes are reused for unchanged files), so a run by
    hand never works from a stale list."""
    found = scan_sources(cfg)
    return [Unit(**u) for u in found["units"]], list(found["skipped"])


def run_ingest(cfg: Any) -> dict[str, Any]:
    """Run the stage for ``cfg``; returns the report (also written to ``reports/ingest.json``)."""
    cfg = settings(cfg)
    t0 = time.perf_counter()
    out_dir = Path(cfg.paths.data) / "objects"
    st = BuildSettings(cfg.objects, cfg.voxel, str(out_dir), build_hash(cfg.objects, cfg.voxel))
    reports = Path(cfg.paths.reports)
    with stage_run("ingest", cfg, PARAMS) as run:
        units, skipped = _inputs(cfg)
        n_inputs = len(units)  # meshes tried (files passed over by the scan are listed, not counted)
        out_dir.mkdir(parents=True, exist_ok=True)
        entries: list[dict | None] = [None] * len(units)
        todo: list[int] = []
        for i, u in enumerate(units):
            e = _reusable(out_dir / f"{u.object_id}.npz", unit_hash(st, u))
            if e is None:
                todo.append(i)
            else:
                entries[i] = e
        if len(todo) < len(units):
            log.info("ingest: reusing %d object files made with the same params", len(units) - len(todo))
        timings: list[tuple[float, float]] = []
        jobs = [(units[i].to_dict(), st) for i in todo]
        results = run_map(make_executor(cfg), make_object, jobs, desc="ingest") if jobs else []
        for i, res in zip(todo, results):
            if "ok" in res:
                entries[i] = res["ok"]
                timings.append((res["seconds"], res["voxel_seconds"]))
            else:
                skipped.append(res["skip"])
                log.warning("skipped %s: %s", res["skip"]["path"], res["skip"]["reason"])
        made = [e for e in entries if e is not None]
        prune(out_dir, {e["file"] for e in made})
        write_json(out_dir / "manifest.json", {"params_hash": st.params_hash, "objects": made})
        counts = {c: 0 for c in catalog.CATEGORY_NAMES}
        for e in made:
            counts[e["category"]] += 1
        report = {
            "objects": len(made),
            "categories": {c: n for c, n in counts.items() if n > 0},
            "skipped": skipped,
            "repaired": [
                {"object_id": e["object_id"], "source_path": e["source_path"], "repairs": e["repairs"]}
                for e in made
                if e["repairs"]
            ],
            "labelled": sum(1 for e in made if e["labelled"]),
            "reused": len(units) - len(todo),
            "seconds": round(time.perf_counter() - t0, 3),
            "seconds_per_object": round(float(np.mean([t for t, _ in timings])), 4) if timings else None,
            "voxel_seconds_per_object": round(float(np.mean([v for _, v in timings])), 4) if timings else None,
            "provenance": provenance(cfg, ("seed", *PARAMS), {"seed": cfg.seed}, "float64"),
        }
        write_json(reports / "ingest.json", report)
        write_metrics(reports, "ingest", ingest_metrics(report))
        if made:
            render_gallery(
                out_dir,
                made,
                reports / "ingest" / "gallery.png",
                per_category=cfg.ingest.gallery.per_category,
                max_objects=cfg.ingest.gallery.max_objects,
            )
        run.log_metrics(
            {
                "objects": len(made),
                "skipped": len(skipped),
                "seconds": report["seconds"],
                **{f"category.{c}": n for c, n in report["categories"].items()},
            }
        )
        run.log_artifact(reports / "ingest.json")
        run.log_artifact(reports / "ingest" / "gallery.png", "ingest")
        log.info(
            "ingest: %d objects in %d categories, %d skipped, %d repaired (%s)",
            len(made),
            len(report["categories"]),
            len(skipped),
            len(report["repaired"]),
            reports / "ingest.json",
        )
        failed = n_inputs - len(made)
        if not made or failed > cfg.objects.max_failed_fraction * n_inputs:
            first = "; ".join(f"{s['path']}: {s['reason']}" for s in skipped[:3])
            raise StageFailed(
                f"ingest: {len(made)} usable meshes among {n_inputs} inputs, {failed} failed — over "
                f"objects.max_failed_fraction={cfg.objects.max_failed_fraction:g}"
                f"{': ' + first if first else ''}. Every skip is listed in {reports / 'ingest.json'}."
            )
    return report
