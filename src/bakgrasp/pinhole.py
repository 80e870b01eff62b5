"""The pinhole camera's geometry, shared by the planner's depth input and the simulated camera.

Optical frame (OpenCV's): x right, y down, z forward; pixel (u, v) = (column, row) from the top-left, its
centre at (u, v).  A point at depth z images at u = f_x·X/z + c_x, v = f_y·Y/z + c_y, so back-projection
is X = (u − c_x)·z/f_x, Y = (v − c_y)·z/f_y, Z = z.  A camera pose is the 4 × 4 optical-frame → world
transform.
"""

from __future__ import annotations

import numpy as np

from .schema import Intrinsics


def camera_pose(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4×4 optical-frame → world (x right, y down, z along the view direction)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera: the view direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def backproject(depth: np.ndarray, intr: Intrinsics, pose: np.ndarray | None = None) -> np.ndarray:
    """Points [M, 3] (world if ``pose`` given, else optical frame) of the valid (> 0, finite) pixels."""
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u]
    pts = np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=1)
    if pose is not None:
        pts = pts @ pose[:3, :3].T + pose[:3, 3]
    return pts
