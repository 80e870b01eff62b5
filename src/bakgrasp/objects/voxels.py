"""50³ binary occupancy grids and the affine map from the object frame to voxel coordinates.

The object's bounding box is centred in the grid and scaled isotropically so its largest extent spans
``R − 2·padding`` cells::

    u = s · (x − c) + R/2,      s = (R − 2·padding) / max(extent),   c = bounding-box centre

so cell ``(i, j, k)`` covers ``u ∈ [i, i+1) × [j, j+1) × [k, k+1)`` and its centre is ``u = i + ½``.
``transform`` is the 4×4 matrix of this map (``u = T @ [x, 1]``): grasp points and normals go into the
network's frame with it.

A cell is occupied when it meets the solid: every cell the surface passes through (sampled on each
triangle with a barycentric lattice finer than half a cell, so a 2 mm knife blade still shows up) plus
every cell enclosed by those (``scipy.ndimage.binary_fill_holes``).  About 5–40 ms per object.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def voxel_transform(bounds: np.ndarray, resolution: int = 50, padding: int = 1) -> np.ndarray:
    """4×4 affine object frame → voxel coordinates for an axis-aligned ``bounds`` [[min], [max]]."""
    if resolution <= 2 * padding:
        raise ValueError(f"voxel.resolution={resolution} must exceed 2·voxel.padding={2 * padding}")
    bounds = np.asarray(bounds, dtype=np.float64)
    extent = float(np.max(bounds[1] - bounds[0]))
    if not np.isfinite(extent) or extent <= 0:
        raise ValueError(f"cannot voxelise: degenerate bounds {bounds.tolist()}")
    s = (resolution - 2 * padding) / extent
    c = bounds.mean(axis=0)
    T = np.eye(4)
    T[:3, :3] *= s
    T[:3, 3] = resolution / 2.0 - s * c
    return T


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points [..., 3] through the affine T."""
    return points @ T[:3, :3].T + T[:3, 3]


def surface_points(triangles: np.ndarray, spacing: float, max_div: int = 128) -> np.ndarray:
    """Points on every triangle [F,3,3], no two lattice neighbours further apart than ``spacing``."""
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    ndiv = np.clip(np.ceil(edges / spacing).astype(np.int64), 1, max_div)
    out = []
    for n in np.unique(ndiv):
        tri = triangles[ndiv == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        w1, w2 = i[keep] / n, j[keep] / n
        w0 = 1.0 - w1 - w2
        bary = np.stack([w0, w1, w2], axis=1)  # [P,3]
        out.append(np.einsum("pk,fkd->fpd", bary, tri).reshape(-1, 3))
    return np.concatenate(out, axis=0)


def voxelize(
    vertices: np.ndarray, faces: np.ndarray, resolution: int = 50, padding: int = 1, transform: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(occupancy bool [R,R,R], 4×4 transform) of a closed triangle mesh."""
    vertices = np.asarray(vertices, dtype=np.float64)
    T = (
        transform
        if transform is not None
        else voxel_transform(np.stack([vertices.min(0), vertices.max(0)]), resolution, padding)
    )
    uv = apply(T, vertices)
    tris = uv[np.asarray(faces)]
    pts = surface_points(tris, spacing=0.5)
    idx = np.floor(pts).astype(np.int64)
    inside = np.all((idx >= 0) & (idx < resolution), axis=1)
    idx = idx[inside]
    grid = np.zeros((resolution,) * 3, dtype=bool)
    grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    grid = ndimage.binary_fill_holes(grid)
    return grid, T
