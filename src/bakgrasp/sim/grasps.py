"""The paper's grasp grid (Sec. 3.3) and grasp poses.

A grasp is x = (p, n, ψ, d) ∈ R⁸: a surface point p, its unit outward normal n, the gripper roll ψ and the
standoff d.  Per object: 500 surface points (area-uniform, seeded) × ψ ∈ {0, π/4, π/2} × d ∈ {0, 2, 4} cm
= 4,500 grasps, ordered point-major (grasp g = (i·|ψ| + j)·|d| + k).

Pose: the gripper's approach axis z_g = −n; its closing axis y_g is the reference tangent t¹(n) (the
same deterministic frame as the contact tangents of :mod:`bakgrasp.sim.metrics`) rotated by ψ about z_g.
"""
from __future__ import annotations

import numpy as np
import trimesh

from .metrics import tangent_frame

ROLLS = (0.0, np.pi / 4, np.pi / 2)
STANDOFFS = (0.0, 0.02, 0.04)


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` area-uniform surface points, their outward unit face normals, and their face ids."""
    pts, fid = trimesh.sample.sample_surface(mesh, n, seed=int(seed))
    normals = mesh.face_normals[fid]
    return np.asarray(pts, np.float64), np.asarray(normals, np.float64), np.asarray(fid, np.int64)


def grasp_grid(points: np.ndarray, normals: np.ndarray, rolls=ROLLS, standoffs=STANDOFFS) -> np.ndarray:
    """[P·|ψ|·|d|, 8] grasps (p, n, ψ, d), point-major."""
    P = len(points)
    R, D = len(rolls), len(standoffs)
    g = np.empty((P, R, D, 8), dtype=np.float64)
    g[..., 0:3] = points[:, None, None, :]
    g[..., 3:6] = normals[:, None, None, :]
    g[..., 6] = np.asarray(rolls)[None, :, None]
    g[..., 7] = np.asarray(standoffs)[None, None, :]
    return g.reshape(P * R * D, 8)


def gripper_rotation(normals: np.ndarray, rolls: np.ndarray) -> np.ndarray:
    """Rotation matrices [N, 3, 3] whose columns are the gripper axes (x_g, y_g, z_g) in the object frame."""
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    z = -n
    t1, t2 = tangent_frame(n)
    c, s = np.cos(rolls)[:, None], np.sin(rolls)[:, None]
    y = c * t1 + s * t2
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def to_world(R: np.ndarray, origin: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Gripper-frame points ``local`` [M, 3] → object frame for each pose: [N, M, 3]."""
    return origin[:, None, :] + np.einsum("nij,mj->nmi", R, local)
