"""From a raw mesh to a dataset object: validate, repair, align to principal axes, centre, scale.

Steps (every object, generated or imported):

1. **validate** — faces present, finite coordinates, at most ``objects.max_faces`` faces, a plausible raw
   size; a failure raises :class:`MeshError` whose message says what is wrong.
2. **repair** — merge duplicate vertices, drop degenerate/duplicate faces, fill small holes, make the
   winding consistent and outward; each repair done is reported.  Still open → ``MeshError``.
3. **align** — rotate onto the principal axes of inertia (x: smallest moment, i.e. the long axis;
   right-handed), centre of mass at the origin, signs fixed so the surface's skewness is positive along
   the two most skewed axes (the third follows), so the result does not depend on the input's pose.
4. **scale** — ``objects.scale: category``: largest extent := a size drawn from the category's range
   (the paper's "scaled to real-world size based on the category"); ``source``: keep the file's size in
   ``objects.units`` and refuse implausible sizes (the usual mm-for-m mistake).
5. **mass properties** — volume, centre of mass, inertia tensor per unit density (kg m² per kg m⁻³).

Part labels travel with the faces: dropped faces drop their labels, faces added by hole filling take
the label of the nearest original face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymeshfix
import trimesh
from scipy.spatial import cKDTree

from .. import catalog

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class MeshError(ValueError):
    """A mesh that cannot become a dataset object; the message names what is wrong."""


@dataclass
class Prepared:
    mesh: trimesh.Trimesh
    face_part: np.ndarray
    scale: float
    rotation: np.ndarray
    repairs: list[str] = field(default_factory=list)


def validate(mesh: trimesh.Trimesh, max_faces: int) -> None:
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise MeshError("empty mesh: no faces")
    bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
    if bad:
        raise MeshError(f"{bad} vertices have non-finite coordinates (NaN/inf)")
    if len(mesh.faces) > max_faces:
        raise MeshError(
            f"{len(mesh.faces):,} faces exceeds objects.max_faces={max_faces:,} (decimate the mesh or raise the limit)"
        )
    if mesh.faces.max() >= len(mesh.vertices) or mesh.faces.min() < 0:
        raise MeshError("face indices out of range of the vertex list")
    ext = float(np.max(mesh.extents))
    if not (1e-6 < ext < 1e6):
        raise MeshError(f"absurd size: largest extent {ext:.3g} source units")


def _carry_labels(labels: np.ndarray | None, mask: np.ndarray) -> np.ndarray | None:
    return None if labels is None else labels[mask]


def _nearest_labels(labels: np.ndarray | None, old_centres: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray | None:
    """Labels of ``mesh``'s faces from the nearest face of the mesh before a repair changed its faces."""
    if labels is None:
        return None
    _, nearest = cKDTree(old_centres).query(mesh.triangles_center)
    return labels[nearest]


MIN_PART_AREA = 1e-3  # open fragments with less than this share of the surface are dropped, not repaired


def repair(mesh: trimesh.Trimesh, labels: np.ndarray | None) -> tuple[trimesh.Trimesh, np.ndarray | None, list[str]]:
    """Make a mesh a closed, consistently wound solid; returns it, its labels and every repair done.

    A ladder, each rung only for what the one before left open (a closed mesh is never touched):

    1. merge vertices split at texture/normal seams, drop degenerate and duplicate faces;
    2. per connected part: fill small holes (trimesh), else MeshFix (Attene 2010, ``pymeshfix``) on that
       part alone — MeshFix on a whole multi-part mesh keeps only its largest part; open fragments with
       under 0.1 % of the surface are dropped;
    3. if a part is still open: the whole mesh remeshed watertight by Manifold (Huang et al. 2018, as
       ACRONYM does for ShapeNet; ``point-cloud-utils``), refused when it changes the size by over 5 %;
    4. closed parts that overlap (a handle inside a body) are united (boolean union, manifold3d), so the
       volume, centre of mass and inertia count every point of the solid once.

    Labels follow the faces: dropped faces drop theirs, new faces take the nearest original face's."""
    done: list[str] = []
    mesh = mesh.copy()
    if mesh.is_watertight and mesh.is_winding_consistent:
        return _orient(mesh, labels, done)
    nv = len(mesh.vertices)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if len(mesh.vertices) < nv:
        done.append(f"merged {nv - len(mesh.vertices)} duplicate vertices (seams)")
    mask = mesh.nondegenerate_faces()
    if not mask.all():
        labels = _carry_labels(labels, mask)
        mesh.update_faces(mask)
        done.append(f"removed {int((~mask).sum())} degenerate faces")
    uniq = np.zeros(len(mesh.faces), dtype=bool)
    uniq[mesh.unique_faces()] = True
    if not uniq.all():
        labels = _carry_labels(labels, uniq)
        mesh.update_faces(uniq)
        done.append(f"removed {int((~uniq).sum())} duplicate faces")
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError("empty mesh: no faces left after removing degenerate faces")
    if not mesh.is_watertight:
        mesh, labels = _close_parts(mesh, labels, done)
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        done.append("made face winding consistent")
    return _orient(mesh, labels, done)


def _orient(mesh: trimesh.Trimesh, labels, done: list[str]):
    if mesh.volume < 0:
        mesh.invert()
        done.append("flipped inward-facing normals")
    return mesh, labels, done


def _parts(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Face indices of each connected part (sharing edges), largest first."""
    groups = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)))
    return sorted((np.sort(g) for g in groups), key=len, reverse=True)


def _close_parts(mesh: trimesh.Trimesh, labels, done: list[str]):
    open_edges = _boundary_edges(mesh)
    area = mesh.area
    pieces, piece_labels, filled, fixed, dropped = [], [], 0, 0, 0
    for faces in _parts(mesh):
        part = mesh.submesh([faces], append=True, repair=False)
        lab = None if labels is None else labels[faces]
        if part.is_watertight:
            pieces.append(part), piece_labels.append(lab)
            continue
        if part.area < MIN_PART_AREA * area:
            dropped += 1
            continue
        centres = part.triangles_center.copy()
        trimesh.repair.fill_holes(part)
        if part.is_watertight:
            filled += 1
        else:
            part = _meshfix(mesh.submesh([faces], append=True, repair=False))
            if part is None:
                return _remesh(mesh, labels, done, open_edges)
            fixed += 1
        pieces.append(part), piece_labels.append(_nearest_labels(lab, centres, part))
    if dropped:
        done.append(f"dropped {dropped} open fragments (under {MIN_PART_AREA:.1%} of the surface each)")
    if filled:
        done.append(f"filled holes in {filled} part(s) ({open_edges} open edges)")
    if fixed:
        done.append(f"closed {fixed} part(s) with MeshFix")
    if not pieces:
        raise MeshError(f"not watertight beyond repair: only open fragments ({open_edges} open edges)")
    out = trimesh.util.concatenate(pieces) if len(pieces) > 1 else pieces[0]
    lab = None if labels is None else np.concatenate(piece_labels)
    if len(pieces) > 1:
        out, lab = _unite(out, lab, len(pieces), done)
    return out, lab


def _meshfix(part: trimesh.Trimesh) -> trimesh.Trimesh | None:
    try:
        v, f = pymeshfix.clean_from_arrays(
            np.ascontiguousarray(part.vertices, np.float64),
            np.ascontiguousarray(part.faces, np.int32),
            remove_smallest_components=False,
        )
    except Exception:  # noqa: BLE001 — MeshFix gives up on some inputs: the next rung takes over
        return None
    if len(f) == 0:
        return None
    out = trimesh.Trimesh(v, f, process=False)
    ext0, ext1 = part.extents, out.extents
    if not out.is_watertight or np.abs(ext1 - ext0).max() > 0.05 * ext0.max():
        return None  # MeshFix dropped or changed too much of the part
    return out


def _remesh(mesh: trimesh.Trimesh, labels, done: list[str], open_edges: int):
    # lazy: ~1 s to import; only a mesh that needs the watertight fallback uses it
    import point_cloud_utils as pcu

    v, f = pcu.make_mesh_watertight(
        np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32), resolution=20_000
    )
    out = trimesh.Trimesh(v, f, process=True)
    ext0 = mesh.extents
    change = float(np.abs(out.extents - ext0).max() / ext0.max())
    if not out.is_watertight or change > 0.05:
        raise MeshError(
            f"not watertight beyond repair: {open_edges} open edges; the Manifold remesh "
            f"{'is still open' if not out.is_watertight else f'changed the size by {change:.0%}'}"
        )
    lab = _nearest_labels(labels, mesh.triangles_center, out)
    done.append(f"remeshed watertight with Manifold ({open_edges} open edges; size changed {change:.1%})")
    return out, lab


def _unite(mesh: trimesh.Trimesh, labels, n: int, done: list[str]):
    """Boolean union of closed parts that overlap (their summed volume exceeds the union's)."""
    parts = [mesh.submesh([g], append=True, repair=False) for g in _parts(mesh)]
    try:
        union = trimesh.boolean.union(parts, engine="manifold")
    except Exception:  # noqa: BLE001 — keep the parts; say so
        done.append(f"kept {n} closed parts as they are (boolean union failed)")
        return mesh, labels
    if abs(union.volume - sum(p.volume for p in parts)) <= 1e-6 * abs(union.volume):
        return mesh, labels  # disjoint parts: the mass properties already count each point once
    done.append(f"united {n} overlapping closed parts (boolean union)")
    return union, _nearest_labels(labels, mesh.triangles_center, union)


def _boundary_edges(mesh: trimesh.Trimesh) -> int:
    edges = mesh.edges_sorted
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int((counts != 2).sum())


def principal_frame(mesh: trimesh.Trimesh) -> np.ndarray:
    """4×4 rigid transform: centre of mass → origin, principal axes (ascending moments) → x, y, z."""
    com = mesh.center_mass
    I = mesh.moment_inertia  # about the centre of mass
    w, V = np.linalg.eigh(I)
    order = np.argsort(w, kind="stable")
    V = V[:, order]
    # Deterministic signs: the skewness of the (area-weighted) surface is made positive along the two
    # most skewed axes, the third follows from right-handedness (a mirror-symmetric axis has no sign).
    c = (mesh.triangles_center - com) @ V
    a = mesh.area_faces / mesh.area_faces.sum()
    skew = (a @ c**3) / np.maximum(a @ c**2, 1e-300) ** 1.5
    i, j = sorted(np.argsort(-np.abs(skew), kind="stable")[:2])
    k = 3 - i - j
    for ax in (i, j):
        if skew[ax] < 0:
            V[:, ax] = -V[:, ax]
    V[:, k] = np.cross(V[:, (k + 1) % 3], V[:, (k + 2) % 3])
    T = np.eye(4)
    T[:3, :3] = V.T
    T[:3, 3] = -V.T @ com
    return T


def prepare(
    mesh: trimesh.Trimesh,
    face_part: np.ndarray | None,
    category: str,
    rng: np.random.Generator,
    *,
    scale: str = "category",
    units: str = "m",
    max_faces: int = 500_000,
    size_tolerance: float = 2.0,
) -> Prepared:
    """Validate, repair, align, scale; raises :class:`MeshError` with the reason when it cannot."""
    cat = catalog.get(category)
    if face_part is not None and len(face_part) != len(mesh.faces):
        raise ValueError(f"{len(face_part)} part labels for {len(mesh.faces)} faces")
    validate(mesh, max_faces)
    mesh, face_part, repairs = repair(mesh, face_part)
    vol = float(mesh.volume)
    box_vol = float(np.prod(np.maximum(mesh.extents, 1e-12)))
    if not np.isfinite(vol) or vol <= 1e-9 * box_vol or vol <= 0:
        raise MeshError(f"zero volume ({vol:.3g} vs bounding box {box_vol:.3g}): a flat or inside-out surface")
    T = principal_frame(mesh)
    mesh.apply_transform(T)
    extent = float(np.max(mesh.extents))
    lo, hi = cat.size_range
    if scale == "category":
        s = float(rng.uniform(lo, hi)) / extent
    elif scale == "source":
        if units not in UNITS:
            raise MeshError(f"objects.units={units!r} is not one of {', '.join(UNITS)}")
        s = UNITS[units]
        size = extent * s
        if not (lo / size_tolerance <= size <= hi * size_tolerance):
            hint = ""
            for u, f in UNITS.items():
                if lo / size_tolerance <= extent * f <= hi * size_tolerance and u != units:
                    hint = f"; in {u} it would be {extent * f:.3g} m — units in {u}? set objects.units={u}"
                    break
            raise MeshError(
                f"absurd size: largest extent {size:.4g} m is outside the plausible range for "
                f"{category} ({lo}–{hi} m, ×{size_tolerance} slack){hint}"
            )
    else:
        raise MeshError(f"objects.scale={scale!r} must be 'category' or 'source'")
    mesh.apply_scale(s)
    # re-centre exactly (scaling about the origin keeps the CoM there up to round-off)
    mesh.apply_translation(-mesh.center_mass)
    labels = face_part if face_part is not None else np.full(len(mesh.faces), -1, dtype=np.int16)
    return Prepared(mesh=mesh, face_part=labels.astype(np.int16), scale=s, rotation=T[:3, :3], repairs=repairs)
