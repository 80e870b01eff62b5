"""The ``ingest`` stage: meshes → aligned, scaled, part-labelled objects with 50³ voxels.

Outputs (all written atomically):

* ``data/objects/<object_id>.npz`` — one per object (contract in :mod:`bakgrasp.objects.store`);
* ``data/objects/manifest.json`` — the objects in order, with category, variant, faces and extent;
* ``reports/ingest.json`` — ``{objects, categories{name: n}, skipped[{path, reason}], repaired[...], ...}``;
* ``reports/ingest/gallery.png`` — objects coloured by part, for a person to look at.

Resumable: an object file whose ``params_hash`` matches the current config is reused, so an interrupted
run continues where it stopped; files of objects no longer asked for are removed.  A bad mesh never
stops the stage: it lands in ``skipped`` with the reason, and the stage exits non-zero only when no
object at all could be made.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from omegaconf import DictConfig, OmegaConf

from .. import catalog
from ..config import code_fingerprint, section_hash
from ..io import prune, write_json
from ..parallel import make_executor, run_map
from ..tracking import stage_run
from .generators import generate
from .prepare import MeshError, prepare
from .sources import Unit, list_units, object_seed, read_labels
from .store import ObjectRecord
from .voxels import voxelize

log = logging.getLogger(__name__)
PARAMS = ("seed", "objects", "voxel", "ingest", "paths")  # what dvc.yaml declares for the stage


class NoObjectsError(SystemExit):
    pass


def _settings(cfg: DictConfig) -> dict[str, Any]:
    o = cfg.objects
    return dict(
        out_dir=str(Path(cfg.paths.data) / "objects"),
        scale=str(OmegaConf.select(o, "scale", default="category")),
        units=str(OmegaConf.select(o, "units", default="m")),
        max_faces=int(OmegaConf.select(o, "max_faces", default=500_000)),
        max_file_mb=float(OmegaConf.select(o, "max_file_mb", default=200)),
        size_tolerance=float(OmegaConf.select(o, "size_tolerance", default=2.0)),
        resolution=int(cfg.voxel.resolution),
        padding=int(cfg.voxel.padding),
        params_hash=_content_hash(cfg),
    )


COUNT_KEYS = ("categories", "per_category", "total")  # which objects, not what each one is


def _content_hash(cfg: DictConfig) -> str:
    """What makes one object's file: the object and voxel settings except the counts, and the code."""
    objects = {k: v for k, v in OmegaConf.to_container(cfg.objects, resolve=True).items() if k not in COUNT_KEYS}
    code = code_fingerprint(*(f"objects/{m}.py" for m in ("generators", "builder", "prepare", "voxels", "sources",
                                                         "store")), "catalog.py")  # not the gallery
    return section_hash(cfg, ("voxel",), extra=[objects, code])


def _load_mesh(path: Path, max_file_mb: float) -> trimesh.Trimesh:
    if not path.is_file():
        raise MeshError("file not found")
    size = path.stat().st_size
    if size == 0:
        raise MeshError("empty file (0 bytes)")
    if size > max_file_mb * 2 ** 20:
        raise MeshError(f"file is {size / 2 ** 20:.0f} MiB, over objects.max_file_mb={max_file_mb:g}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 — any parser error means an unreadable file
        raise MeshError(f"cannot read {path.suffix} file: {type(exc).__name__}: {str(exc)[:200]}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"no triangle mesh in the file (got {type(loaded).__name__})")
    return loaded


DEFAULT_BUILD = dict(scale="category", units="m", max_faces=500_000, max_file_mb=200.0, size_tolerance=2.0,
                     resolution=50, padding=1, params_hash="")


def build_object(unit: Unit, st: dict[str, Any]) -> tuple[ObjectRecord, float]:
    """One unit → its object record (mesh generated or read, repaired, aligned, scaled, voxelised) and the
    voxelisation time.  Raises :class:`MeshError` for a mesh it cannot use."""
    rng = np.random.default_rng(unit.seed)
    notes: list[str] = []
    if unit.source == "procedural":
        g = generate(unit.category, rng)
        mesh, labels, variant = g.mesh, g.face_part, g.variant
    else:
        path = Path(unit.path)
        mesh = _load_mesh(path, st["max_file_mb"])
        labels, why = read_labels(path, unit.category, len(mesh.faces))
        if why:
            notes.append(why)
        variant = path.stem
    prep = prepare(mesh, labels, unit.category, rng, scale=st["scale"] if unit.source != "procedural" else "category",
                   units=st["units"], max_faces=st["max_faces"], size_tolerance=st["size_tolerance"])
    t1 = time.perf_counter()
    m = prep.mesh
    grid, T = voxelize(m.vertices, m.faces, st["resolution"], st["padding"])
    t_vox = time.perf_counter() - t1
    cat = catalog.get(unit.category)
    labelled = bool((prep.face_part >= 0).all())
    rec = ObjectRecord(
        object_id=unit.object_id, category=unit.category, source=unit.source, variant=variant,
        source_path=unit.path, vertices=m.vertices, faces=m.faces, face_part=prep.face_part,
        part_names=cat.parts, labelled=labelled, scale=prep.scale, volume=float(m.volume),
        center_mass=m.center_mass, inertia=m.moment_inertia, voxels=grid, voxel_transform=T,
        params_hash=_unit_hash(st, unit), seed=unit.seed, repairs=tuple(prep.repairs + notes),
    )
    return rec, t_vox


def procedural_record(category: str, index: int = 0, seed: int = 0, **settings: Any) -> ObjectRecord:
    """The procedural object ``<category>_<index>`` exactly as ``ingest`` builds it with the default
    settings, in memory (for tests, benchmarks and the emulated cell)."""
    unit = Unit(object_id=f"{category}_{index:04d}", category=category, source="procedural",
                seed=object_seed(seed, category, index), index=index)
    return build_object(unit, {**DEFAULT_BUILD, **settings})[0]


def make_object(job: tuple[dict, dict]) -> dict[str, Any]:
    """Worker: one unit → an object file; returns ``{"ok": entry}`` or ``{"skip": {path, reason}}``."""
    unit_d, st = job
    unit = Unit(**unit_d)
    out = Path(st["out_dir"]) / f"{unit.object_id}.npz"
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


def _unit_hash(st: dict, unit: Unit) -> str:
    return f"{st['params_hash']}:{unit.seed}:{unit.path}:{unit.fingerprint}"


def _entry(rec: ObjectRecord, path: Path) -> dict[str, Any]:
    return dict(object_id=rec.object_id, file=path.name, category=rec.category, variant=rec.variant,
                source=rec.source, source_path=rec.source_path, faces=int(len(rec.faces)),
                extent_m=[round(float(x), 5) for x in rec.extents], volume_m3=float(rec.volume),
                labelled=rec.labelled, occupied_voxels=int(rec.voxels.sum()), repairs=list(rec.repairs))


def _reusable(path: Path, want_hash: str) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        rec = ObjectRecord.load(path)
    except ValueError:
        return None  # corrupt or from another version: make it again
    return _entry(rec, path) if rec.params_hash == want_hash else None


def run_ingest(cfg: DictConfig) -> dict[str, Any]:
    """Run the stage for ``cfg``; returns the report (also written to ``reports/ingest.json``)."""
    t0 = time.perf_counter()
    st = _settings(cfg)
    out_dir = Path(st["out_dir"])
    reports = Path(cfg.paths.reports)
    out_dir.mkdir(parents=True, exist_ok=True)
    units, pre_skipped = list_units(cfg)
    with stage_run("ingest", cfg, PARAMS) as run:
        entries: list[dict | None] = [None] * len(units)
        todo: list[int] = []
        for i, u in enumerate(units):
            e = _reusable(out_dir / f"{u.object_id}.npz", _unit_hash(st, u))
            if e is None:
                todo.append(i)
            else:
                entries[i] = e
        if len(todo) < len(units):
            log.info("ingest: reusing %d object files made with the same params", len(units) - len(todo))
        skipped: list[dict] = [dict(path=s.path, reason=s.reason) for s in pre_skipped]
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
        write_json(out_dir / "manifest.json", {"params_hash": st["params_hash"], "objects": made})
        counts = {c: 0 for c in catalog.CATEGORY_NAMES}
        for e in made:
            counts[e["category"]] += 1
        report = {
            "objects": len(made),
            "categories": {c: n for c, n in counts.items() if n > 0},
            "skipped": skipped,
            "repaired": [{"object_id": e["object_id"], "repairs": e["repairs"]} for e in made if e["repairs"]],
            "labelled": sum(1 for e in made if e["labelled"]),
            "reused": len(units) - len(todo),
            "seconds": round(time.perf_counter() - t0, 3),
            "seconds_per_object": round(float(np.mean([t for t, _ in timings])), 4) if timings else None,
            "voxel_seconds_per_object": round(float(np.mean([v for _, v in timings])), 4) if timings else None,
        }
        write_json(reports / "ingest.json", report)
        if made:
            from .gallery import render_gallery

            render_gallery(out_dir, made, reports / "ingest" / "gallery.png",
                           per_category=int(OmegaConf.select(cfg, "ingest.gallery.per_category", default=2)),
                           max_objects=int(OmegaConf.select(cfg, "ingest.gallery.max_objects", default=26)))
        run.log_metrics({"objects": len(made), "skipped": len(skipped), "seconds": report["seconds"],
                         **{f"category.{c}": n for c, n in report["categories"].items()}})
        run.log_artifact(reports / "ingest.json")
        run.log_artifact(reports / "ingest" / "gallery.png", "ingest")
    if not made:
        first = "; ".join(f"{s['path']}: {s['reason']}" for s in skipped[:3])
        raise NoObjectsError(f"ingest: no usable mesh among {len(units) + len(pre_skipped)} inputs "
                             f"({len(skipped)} skipped{': ' + first if first else ''}). See {reports / 'ingest.json'}.")
    return report
