"""A Kinect-like depth camera: pinhole intrinsics, PyBullet rendering, a sensor noise model (back-projection and
the optical frame: :mod:`bakgrasp.pinhole`).

Intrinsics (Kinect v1 depth stream, the usual calibration): 640 × 480 px, f_x = f_y = 525 px,
c_x = 319.5, c_y = 239.5 (pixel (u, v) = column, row from the top-left; its centre is at (u, v)).
Optical frame: x right, y down, z forward.  A point at depth z images at u = f_x·X/z + c_x,
v = f_y·Y/z + c_y, so back-projection is X = (u − c_x)·z/f_x, Y = (v − c_y)·z/f_y, Z = z.

Noise (``conf/emulate/`` ``camera.noise``; Nguyen, Izadi & Lovell 2012, Khoshelham & Elberink 2012):

* axial  σ_z(z) = scale · (0.0012 + 0.0019·(z − 0.4)²) m, Gaussian, per pixel;
* quantisation: disparity steps of 1/8 px ⇒ depth steps Δz = q·z² with q = 2.85·10⁻³ m⁻¹;
* missing pixels where the surface is seen at a grazing angle (view ray vs surface normal > ``grazing``
  degrees) and a small random ``dropout`` fraction; missing = 0 (the Kinect convention);
* nothing nearer than ``near`` (0.5 m) or farther than ``far`` (4 m) is measured.
"""

from __future__ import annotations

import numpy as np

from ..pinhole import camera_pose
from ..schema import CameraSettings, Intrinsics  # noqa: F401 — the camera's settings (conf/emulate/)


def _gl_matrices(cam: CameraSettings) -> tuple[list[float], list[float]]:
    """PyBullet (OpenGL, column-major) view and projection matrices matching the intrinsics."""
    i = cam.intrinsics
    T = camera_pose(cam.eye, cam.target)
    # OpenGL camera: x right, y up, looking along −z  ⇒  diag(1, −1, −1) of the optical frame
    gl = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    view = np.eye(4)
    view[:3, :3] = gl.T
    view[:3, 3] = -gl.T @ T[:3, 3]
    n, f, W, H = cam.near * 0.5, cam.far * 1.5, i.width, i.height
    proj = np.zeros((4, 4))
    proj[0, 0] = 2 * i.fx / W
    proj[1, 1] = 2 * i.fy / H
    proj[0, 2] = 1 - 2 * (i.cx + 0.5) / W  # principal point: pixel centre (c_x + ½) in OpenGL's [0, W]
    proj[1, 2] = 2 * (i.cy + 0.5) / H - 1
    proj[2, 2] = -(f + n) / (f - n)
    proj[2, 3] = -2 * f * n / (f - n)
    proj[3, 2] = -1.0
    return view.T.ravel().tolist(), proj.T.ravel().tolist()


def render(p, cid: int, cam: CameraSettings, rgb: bool = False):
    """Exact depth image [H, W] in metres (z along the optical axis; 0 where nothing is hit), and the RGB
    image [H, W, 3] uint8 when ``rgb``.  Uses PyBullet's CPU renderer (works in DIRECT mode)."""
    i = cam.intrinsics
    view, proj = _gl_matrices(cam)
    w, h, img, zbuf, _ = p.getCameraImage(
        i.width,
        i.height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=p.ER_TINY_RENDERER,
        shadow=0,
        flags=p.ER_NO_SEGMENTATION_MASK,
        physicsClientId=cid,
    )
    zb = np.asarray(zbuf, dtype=np.float64).reshape(h, w)
    n, f = cam.near * 0.5, cam.far * 1.5
    depth = f * n / (f - (f - n) * zb)
    depth[zb >= 1.0 - 1e-7] = 0.0
    if rgb:
        return depth, np.asarray(img, dtype=np.uint8).reshape(h, w, 4)[..., :3]
    return depth


def surface_normals(depth: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Per-pixel unit normals [H, W, 3] (optical frame, towards the camera) from depth finite differences;
    NaN where a neighbour is missing."""
    H, W = depth.shape
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    z = np.where(depth > 0, depth, np.nan)
    P = np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=-1)
    du = np.full_like(P, np.nan)
    dv = np.full_like(P, np.nan)
    du[:, 1:-1] = P[:, 2:] - P[:, :-2]
    dv[1:-1] = P[2:] - P[:-2]
    n = np.cross(dv, du)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flip = (n * P).sum(-1) > 0
    return np.where(flip[..., None], -n, n)


def add_noise(depth: np.ndarray, cam: CameraSettings, rng: np.random.Generator) -> np.ndarray:
    """The sensor's measurement of an exact depth image (module docstring)."""
    z = depth.copy()
    valid = (z >= cam.near) & (z <= cam.far)
    if cam.grazing < 90.0:
        i = cam.intrinsics
        nrm = surface_normals(depth, i)
        H, W = depth.shape
        u, v = np.meshgrid(np.arange(W), np.arange(H))
        ray = np.stack([(u - i.cx) / i.fx, (v - i.cy) / i.fy, np.ones_like(z)], axis=-1)
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        cos = -(nrm * ray).sum(-1)
        valid &= ~(np.nan_to_num(cos, nan=1.0) < np.cos(np.deg2rad(cam.grazing)))
    if cam.dropout > 0:
        valid &= rng.random(z.shape) >= cam.dropout
    sigma = cam.noise_scale * (0.0012 + 0.0019 * (z - 0.4) ** 2)
    z = z + rng.standard_normal(z.shape) * sigma
    if cam.quantization > 0:
        step = cam.quantization * np.maximum(z, 1e-6) ** 2
        z = np.round(z / step) * step
    return np.where(valid, z, 0.0)
