"""Constructive solid geometry with part labels: parts are manifold3d solids, the result one watertight mesh.

Every part is tagged with ``Manifold.as_original()``; after the booleans, manifold3d reports for each run
of output triangles which original solid it came from (``run_original_id``/``run_index``), so every face
of the union knows its part exactly — no nearest-surface guessing.  Cavities (``cut``) label the faces
they create with the part they belong to (a mug's inside is its body).
"""

from __future__ import annotations

from typing import Callable, Sequence

import manifold3d as m3d
import numpy as np
import trimesh

from .. import catalog

SEGMENTS = 32  # circular segments of revolved/cylindrical parts: ~1–5k triangles per object


def ccw(points: Sequence[Sequence[float]]) -> np.ndarray:
    """The polygon as a float64 [N,2] array in counter-clockwise order (manifold3d's positive fill)."""
    p = np.asarray(points, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return p if area > 0 else p[::-1].copy()


def section(*contours: Sequence[Sequence[float]]) -> m3d.CrossSection:
    return m3d.CrossSection([ccw(c) for c in contours])


def revolve(profile: Sequence[Sequence[float]], segments: int = SEGMENTS, degrees: float = 360.0) -> m3d.Manifold:
    """Solid of revolution of the (r, z) profile about the z axis."""
    return section(profile).revolve(segments, degrees)


def extrude(shape: m3d.CrossSection | Sequence[Sequence[float]], height: float, center: bool = True) -> m3d.Manifold:
    """Prism of a 2-D shape (x, y) extruded along z by ``height`` (centred on z = 0 by default)."""
    cs = shape if isinstance(shape, m3d.CrossSection) else section(shape)
    solid = cs.extrude(height)
    return solid.translate((0.0, 0.0, -height / 2.0)) if center else solid


def box(sx: float, sy: float, sz: float) -> m3d.Manifold:
    return m3d.Manifold.cube((sx, sy, sz), True)


def cylinder(
    radius: float, height: float, radius_top: float | None = None, segments: int = SEGMENTS, center: bool = False
) -> m3d.Manifold:
    """Cylinder (or frustum) along z."""
    return m3d.Manifold.cylinder(height, radius, radius if radius_top is None else radius_top, segments, center)


def ellipsoid(a: float, b: float, c: float, segments: int = SEGMENTS) -> m3d.Manifold:
    return m3d.Manifold.sphere(1.0, segments).scale((a, b, c))


def ellipse(
    a: float,
    b: float,
    n: int = 32,
    start: float = 0.0,
    stop: float = 2 * np.pi,
    center: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    t = np.linspace(start, stop, n, endpoint=(stop - start) < 2 * np.pi - 1e-9)
    return np.stack([center[0] + a * np.cos(t), center[1] + b * np.sin(t)], axis=1)


def rounded_rect(w: float, h: float, r: float, n: int = 6) -> np.ndarray:
    """Rectangle w×h centred at the origin with corner radius r."""
    r = min(r, w / 2 * 0.999, h / 2 * 0.999)
    pts = []
    for cx, cy, a0 in (
        (w / 2 - r, h / 2 - r, 0.0),
        (-w / 2 + r, h / 2 - r, np.pi / 2),
        (-w / 2 + r, -h / 2 + r, np.pi),
        (w / 2 - r, -h / 2 + r, 1.5 * np.pi),
    ):
        for t in np.linspace(a0, a0 + np.pi / 2, n):
            pts.append((cx + r * np.cos(t), cy + r * np.sin(t)))
    return np.asarray(pts)


class PartBuilder:
    """Collects labelled parts and cavities; :meth:`build` returns (mesh, per-face part id)."""

    def __init__(self, category: str):
        self.category = catalog.get(category)
        self._solids: list[m3d.Manifold] = []
        self._cuts: list[m3d.Manifold] = []
        self._part_of: dict[int, int] = {}

    def _tag(self, part: str, solid: m3d.Manifold) -> m3d.Manifold:
        tagged = solid.as_original()
        self._part_of[tagged.original_id()] = self.category.part_id(part)
        return tagged

    def add(self, part: str, solid: m3d.Manifold) -> "PartBuilder":
        self._solids.append(self._tag(part, solid))
        return self

    def cut(self, part: str, solid: m3d.Manifold) -> "PartBuilder":
        """Subtract ``solid``; the faces it leaves behind belong to ``part``."""
        self._cuts.append(self._tag(part, solid))
        return self

    def build(
        self, relabel: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    ) -> tuple[trimesh.Trimesh, np.ndarray]:
        """Union of the parts minus the cavities → (watertight mesh, int16 part id per face).

        ``relabel(face_centroids, part_ids) → part_ids`` refines labels by geometry (e.g. a rim band).
        """
        if not self._solids:
            raise ValueError(f"{self.category.name}: no parts to build")
        solid = m3d.Manifold.batch_boolean(self._solids, m3d.OpType.Add)
        if self._cuts:
            solid = solid - m3d.Manifold.batch_boolean(self._cuts, m3d.OpType.Add)
        if solid.is_empty() or solid.status() != m3d.Error.NoError:
            raise ValueError(f"{self.category.name}: CSG failed ({solid.status()})")
        out = solid.to_mesh64()
        verts = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
        faces = np.asarray(out.tri_verts, dtype=np.int64)
        labels = np.full(len(faces), -1, dtype=np.int16)
        starts = np.asarray(out.run_index, dtype=np.int64) // 3
        for k, orig in enumerate(out.run_original_id):
            labels[starts[k] : starts[k + 1]] = self._part_of.get(int(orig), -1)
        mesh = trimesh.Trimesh(verts, faces, process=False)
        if relabel is not None:
            labels = relabel(mesh.triangles_center, labels).astype(np.int16)
        if (labels < 0).any():
            raise ValueError(f"{self.category.name}: {int((labels < 0).sum())} faces without a part")
        return mesh, labels

    def band(
        self, part: str, axis: int, lo: float = -np.inf, hi: float = np.inf, only: Sequence[str] | None = None
    ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """A relabel rule: faces with centroid coordinate ``axis`` in [lo, hi] become ``part``
        (restricted to faces currently labelled one of ``only`` when given)."""
        pid = self.category.part_id(part)
        allowed = None if only is None else [self.category.part_id(p) for p in only]

        def rule(centers: np.ndarray, labels: np.ndarray) -> np.ndarray:
            sel = (centers[:, axis] >= lo) & (centers[:, axis] <= hi)
            if allowed is not None:
                sel &= np.isin(labels, allowed)
            labels = labels.copy()
            labels[sel] = pid
            return labels

        return rule


def chain(*rules: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    def rule(centers: np.ndarray, labels: np.ndarray) -> np.ndarray:
        for r in rules:
            labels = r(centers, labels)
        return labels

    return rule
