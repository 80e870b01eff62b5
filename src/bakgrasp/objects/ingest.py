"""One object ingested: a mesh (a file, or the procedural library's) → aligned, scaled, part-labelled object
with its voxels (:class:`~bakgrasp.objects.store.ObjectRecord`); a bad mesh raises :class:`MeshError` naming why."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .. import catalog
from ..config import defaults
from .generators import generate
from .prepare import MeshError, prepare
from .sources import Unit, obj_polygons, object_seed, read_labels
from .store import ObjectRecord
from .voxels import voxelize

log = logging.getLogger(__name__)


def _load_mesh(path: Path, max_file_mb: float) -> trimesh.Trimesh:
    """Read one mesh file; every way it can be unreadable is a :class:`MeshError` saying so."""
    if not path.is_file():
        raise MeshError("file not found")
    size = path.stat().st_size
    if size == 0:
        raise MeshError("empty file (0 bytes)")
    if size > max_file_mb * 2**20:
        raise MeshError(f"file is {size / 2**20:.0f} MiB, over objects.max_file_mb={max_file_mb:g}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except IndexError:  # the parser indexing vertices with a face's entry
        raise MeshError(f"unreadable {path.suffix} file: face indices out of range of the vertex list") from None
    except Exception as exc:  # noqa: BLE001 — any parser error means an unreadable file
        raise MeshError(f"unreadable {path.suffix} file: {type(exc).__name__}: {str(exc)[:200]}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"unreadable {path.suffix} file: no triangle mesh in it (got {type(loaded).__name__})")
    if len(loaded.faces) == 0:
        raise MeshError(
            f"unreadable {path.suffix} file: no faces parsed from {size:,} bytes "
            "(corrupt, or another format under this extension)"
        )
    return loaded


def _per_polygon(path: Path, category: str, mesh: trimesh.Trimesh, labels, why: str):
    """(mesh, labels, note) when the label file has one line per OBJ polygon: the file's polygons fanned
    (:func:`~.sources.obj_polygons`) and each triangle given its polygon's label; else the inputs as they were."""
    poly = obj_polygons(path)
    if poly is None:
        return mesh, labels, why
    V, F, owner = poly
    per_poly, why_poly = read_labels(path, category, int(owner.max()) + 1)
    if per_poly is None:
        return mesh, labels, why
    return trimesh.Trimesh(V, F, process=False), per_poly[owner], None


@dataclass(frozen=True)
class BuildSettings:
    """What a worker needs to make one object (picklable)."""

    objects: Any  # the typed objects section
    voxel: Any  # the typed voxel section
    out_dir: str = ""
    params_hash: str = ""


def unit_hash(st: BuildSettings, unit: Unit) -> str:
    """The params hash an object file carries: the build settings' hash and the unit's seed, path and content."""
    return f"{st.params_hash}:{unit.seed}:{unit.path}:{unit.fingerprint}"


def build_object(unit: Unit, st: BuildSettings) -> tuple[ObjectRecord, float]:
    """One unit → its object record (mesh generated or read, repaired, aligned, scaled, voxelised) and the
    voxelisation time.  Raises :class:`MeshError` for a mesh it cannot use."""
    rng = np.random.default_rng(unit.seed)
    notes: list[str] = []
    o = st.objects
    if unit.source == "procedural":
        g = generate(unit.category, rng)
        mesh, labels, variant = g.mesh, g.face_part, g.variant
        scale, units, tol = "category", "m", 1.0
    else:
        path = Path(unit.path)
        mesh = _load_mesh(path, o.max_file_mb)
        labels, why = read_labels(path, unit.category, len(mesh.faces))
        if why and path.suffix.lower() == ".obj":  # labels per file face (quads, polygons): map them through
            mesh, labels, why = _per_polygon(path, unit.category, mesh, labels, why)  # the triangulation
        if why:
            notes.append(why)
        variant = path.stem
        scale, units, tol = o.scale, o.units, o.size_tolerance
    prep = prepare(
        mesh, labels, unit.category, rng, scale=scale, units=units, max_faces=o.max_faces, size_tolerance=tol
    )
    t1 = time.perf_counter()
    m = prep.mesh
    grid, T = voxelize(m.vertices, m.faces, st.voxel.resolution, st.voxel.padding)
    t_vox = time.perf_counter() - t1
    cat = catalog.get(unit.category)
    labelled = bool((prep.face_part >= 0).all())
    rec = ObjectRecord(
        object_id=unit.object_id,
        category=unit.category,
        source=unit.source,
        variant=variant,
        source_path=unit.path,
        vertices=m.vertices,
        faces=m.faces,
        face_part=prep.face_part,
        part_names=cat.parts,
        labelled=labelled,
        scale=prep.scale,
        volume=float(m.volume),
        center_mass=m.center_mass,
        inertia=m.moment_inertia,
        voxels=grid,
        voxel_transform=T,
        params_hash=unit_hash(st, unit),
        seed=unit.seed,
        repairs=tuple(prep.repairs + notes),
    )
    return rec, t_vox


def procedural_record(category: str, index: int = 0, seed: int = 0) -> ObjectRecord:
    """The procedural object ``<category>_<index>`` exactly as ``ingest`` builds it with the settings of
    ``conf/``, in memory (for tests, benchmarks and the emulated cell)."""
    cfg = defaults()
    unit = Unit(
        object_id=f"{category}_{index:04d}",
        category=category,
        source="procedural",
        seed=object_seed(seed, category, index),
        index=index,
    )
    return build_object(unit, BuildSettings(cfg.objects, cfg.voxel))[0]
