"""The grasp: its one home — the named batch type, the grasp space and the network encoding.

A grasp is x = (p, n, ψ, d) (paper Sec. 3.3): a surface point p, its unit outward normal n, the gripper
roll ψ about the approach axis and the standoff d.  Stored as [N, 8] arrays (the simulation tables, the
shards); everywhere else it is a :class:`Grasps` batch with named fields.  Only this module knows the
column layout.

Pose.  The gripper's approach axis z_g = −n; its closing axis y_g is the reference tangent t¹(n)
(:func:`tangent_frame`: a deterministic frame continuous away from n = ±z) rotated by ψ about z_g;
x_g = y_g × z_g.  :meth:`Grasps.poses` gives the 4 × 4 gripper pose [R | o] with R = (x_g, y_g, z_g) and
o = p + s·n, the palm front s along the normal from p: s = the palm offset of the kinematic approach
where known (the gripper stops at first contact, then backs off by d), else s = d.  A parallel gripper is
symmetric under ψ → ψ + π; rolls are kept in [0, 2π) so a transformed pose is the same matrix.

Grid (:func:`grid` of a :class:`~bakgrasp.schema.GraspSpace`, ``conf/grasp/``): per object ``points``
area-uniform surface points × ``rolls`` × ``standoffs`` (4,500 = 500 × 3 × 3), point-major: grasp
g = (i·|ψ| + j)·|d| + k.  The robot's candidates take ``robot_standoffs`` instead (the paper cut the
standoff from 4 to 3 cm on the hardware); BO searches ψ and d continuously within the robot grid's
[min, max]; the largest standoff the network was trained on is ``max(standoffs)``.

Network encoding (paper Sec. 3.2: "we scale an object mesh to fit inside 50³ … we also scale the grasping
points"):  f = ((u − c)/c, n, ψ/π mod 1, d·d_scale) ∈ R⁸ with u = T·p in voxel coordinates, c = D/2 and T
the object's voxel transform (:func:`encode`, numpy or differentiable torch).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import trimesh

from .schema import GraspSpace

_P, _N, _PSI, _D = slice(0, 3), slice(3, 6), 6, 7  # the [N, 8] layout (only here)
WIDTH = 8


def tangent_frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents orthogonal to the unit normals n [..., 3] (deterministic, continuous away from ±z)."""
    n = np.asarray(n, dtype=np.float64)
    helper = np.where(np.abs(n[..., 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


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


def roll_of(normals: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """The roll ψ ∈ [0, 2π) whose closing axis y_g is ``closing`` [N, 3] (projected onto the tangent plane)."""
    t1, t2 = tangent_frame(normals)
    return np.mod(np.arctan2((closing * t2).sum(-1), (closing * t1).sum(-1)), 2 * np.pi)


def to_world(R: np.ndarray, origin: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Gripper-frame points ``local`` [M, 3] → object frame for each pose: [N, M, 3]."""
    return origin[:, None, :] + np.einsum("nij,mj->nmi", R, local)


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` area-uniform surface points, their outward unit face normals, and their face ids."""
    pts, fid = trimesh.sample.sample_surface(mesh, n, seed=int(seed))
    normals = mesh.face_normals[fid]
    return np.asarray(pts, np.float64), np.asarray(normals, np.float64), np.asarray(fid, np.int64)


@dataclass(frozen=True)
class Grasps:
    """A batch of N grasps: ``point`` [N, 3], unit outward ``normal`` [N, 3], ``roll`` ψ [N] (rad),
    ``standoff`` d [N] (m), in one frame (an object's, a camera's, the world's)."""

    point: np.ndarray
    normal: np.ndarray
    roll: np.ndarray
    standoff: np.ndarray

    # ------------------------------------------------------------------ storage

    @classmethod
    def from_array(cls, x: np.ndarray) -> "Grasps":
        """From the stored [N, 8] layout (a single grasp [8] gives a batch of one)."""
        x = np.asarray(x, dtype=np.float64)
        x = x[None] if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[1] != WIDTH:
            raise ValueError(f"grasps must be an [N, {WIDTH}] array (p, n, ψ, d), got shape {x.shape}")
        return cls(point=x[:, _P], normal=x[:, _N], roll=x[:, _PSI], standoff=x[:, _D])

    def array(self) -> np.ndarray:
        """The stored [N, 8] layout (float64)."""
        out = np.empty((len(self), WIDTH))
        out[:, _P], out[:, _N], out[:, _PSI], out[:, _D] = self.point, self.normal, self.roll, self.standoff
        return out

    def __len__(self) -> int:
        return len(self.roll)

    def __getitem__(self, idx) -> "Grasps":
        """A sub-batch (an index array, a slice, a mask; an integer gives a batch of one)."""
        if isinstance(idx, (int, np.integer)):
            idx = [int(idx)]
        return Grasps(self.point[idx], self.normal[idx], self.roll[idx], self.standoff[idx])

    def replace(self, **fields: Any) -> "Grasps":
        """A copy with some fields replaced (arrays, or scalars broadcast to the batch)."""
        now = dict(point=self.point, normal=self.normal, roll=self.roll, standoff=self.standoff)
        for k, v in fields.items():
            if k not in now:
                raise TypeError(f"Grasps has no field {k!r}")
            now[k] = np.broadcast_to(np.asarray(v, np.float64), np.shape(now[k])).copy()
        return Grasps(**now)

    @staticmethod
    def concat(parts: list["Grasps"]) -> "Grasps":
        return Grasps(
            *(np.concatenate([getattr(g, f) for g in parts]) for f in ("point", "normal", "roll", "standoff"))
        )

    def records(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per grasp: point, normal, roll, standoff."""
        return [
            {"point": p.tolist(), "normal": n.tolist(), "roll": float(r), "standoff": float(d)}
            for p, n, r, d in zip(self.point, self.normal, self.roll, self.standoff)
        ]

    # ------------------------------------------------------------------ geometry

    def unit_normals(self) -> np.ndarray:
        return self.normal / np.linalg.norm(self.normal, axis=-1, keepdims=True)

    def rotations(self) -> np.ndarray:
        """[N, 3, 3] gripper axes (x_g, y_g, z_g) as columns (of the unit normals)."""
        return gripper_rotation(self.unit_normals(), self.roll)

    def poses(self, palm_offset: np.ndarray | None = None) -> np.ndarray:
        """[N, 4, 4] gripper poses [R | p + s·n] (module docstring; s = ``palm_offset``, default d)."""
        s = (
            self.standoff
            if palm_offset is None
            else np.broadcast_to(np.asarray(palm_offset, np.float64), self.roll.shape)
        )
        T = np.zeros((len(self), 4, 4))
        T[:, :3, :3] = self.rotations()
        T[:, :3, 3] = self.point + s[:, None] * self.unit_normals()
        T[:, 3, 3] = 1.0
        return T

    @classmethod
    def from_poses(cls, T: np.ndarray, standoff, palm_offset=None) -> "Grasps":
        """The grasps of gripper poses T [N, 4, 4] (:meth:`poses`' inverse): n = −z_g, ψ the roll whose
        closing axis is y_g, p = o − s·n with s = ``palm_offset`` (default: the standoff d)."""
        T = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
        d = np.broadcast_to(np.asarray(standoff, np.float64), (len(T),)).copy()
        s = d if palm_offset is None else np.broadcast_to(np.asarray(palm_offset, np.float64), (len(T),))
        n = -T[:, :3, 2]
        return cls(point=T[:, :3, 3] - s[:, None] * n, normal=n, roll=roll_of(n, T[:, :3, 1]), standoff=d)

    def transformed(self, F: np.ndarray) -> "Grasps":
        """The same physical grasps in another frame: x' = F x for a similarity F = [s·R | t] (4 × 4);
        points map by F, normals and the closing axis by R, the standoff scales by s."""
        F = np.asarray(F, dtype=np.float64)
        A = F[:3, :3]
        scale = float(np.cbrt(np.linalg.det(A)))
        if scale <= 0 or not np.allclose(A @ A.T, scale**2 * np.eye(3), atol=1e-6 * scale**2):
            raise ValueError("the frame change must be a rotation, a translation and a positive uniform scale")
        R = A / scale
        y = self.rotations()[:, :, 1]
        n2 = self.unit_normals() @ R.T
        return Grasps(
            point=self.point @ A.T + F[:3, 3], normal=n2, roll=roll_of(n2, y @ R.T), standoff=self.standoff * scale
        )

    def moved(self, offset: np.ndarray) -> "Grasps":
        """Translated by ``offset`` [3] (e.g. an object frame's origin in the world)."""
        return Grasps(self.point + np.asarray(offset, np.float64), self.normal, self.roll, self.standoff)


def grid(space: GraspSpace, points: np.ndarray, normals: np.ndarray) -> Grasps:
    """[P·|ψ|·|d|] grasps (p, n, ψ, d) of surface points [P, 3] with their normals on the grid of ``space``,
    point-major."""
    P, R, D = len(points), len(space.rolls), len(space.standoffs)
    shape = (P, R, D)
    return Grasps(
        point=np.broadcast_to(np.asarray(points, np.float64)[:, None, None, :], (*shape, 3)).reshape(-1, 3),
        normal=np.broadcast_to(np.asarray(normals, np.float64)[:, None, None, :], (*shape, 3)).reshape(-1, 3),
        roll=np.broadcast_to(np.asarray(space.rolls, np.float64)[None, :, None], shape).reshape(-1),
        standoff=np.broadcast_to(np.asarray(space.standoffs, np.float64)[None, None, :], shape).reshape(-1),
    )


def rotated_roll(n: np.ndarray, psi: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The roll ψ' ∈ [0, π) of the same physical gripper pose after rotating the object by R."""
    t1, t2 = tangent_frame(n)
    y = np.cos(psi)[:, None] * t1 + np.sin(psi)[:, None] * t2
    n2, y2 = n @ R.T, y @ R.T
    u1, u2 = tangent_frame(n2)
    return np.mod(np.arctan2((y2 * u2).sum(1), (y2 * u1).sum(1)), np.pi)


def encode(
    grasps: "Grasps | np.ndarray | torch.Tensor", T, resolution: int, d_scale: float, R: np.ndarray | None = None
):
    """Network features [..., 8] of grasps (module docstring): a :class:`Grasps` or [N, 8] numpy array →
    float32 numpy (optionally of the object rotated by R about the grid centre: u' = R u, n' = R n, ψ' the
    same gripper's roll); a torch tensor [..., 8] → a differentiable tensor of its dtype (BO's φ(x))."""
    c = resolution / 2.0
    if isinstance(grasps, torch.Tensor):
        if R is not None:
            raise ValueError("encode: rotation is for numpy grasps (training augmentation)")
        x = grasps
        T = torch.as_tensor(T, dtype=x.dtype, device=x.device)
        u = x[..., _P] @ T[:3, :3].T + T[:3, 3] - c
        n = x[..., _N] / x[..., _N].norm(dim=-1, keepdim=True).clamp_min(1e-9)
        psi = torch.remainder(x[..., _PSI : _PSI + 1], torch.pi)
        return torch.cat([u / c, n, psi / torch.pi, x[..., _D : _D + 1] * d_scale], dim=-1)
    g = grasps if isinstance(grasps, Grasps) else Grasps.from_array(grasps)
    T = np.asarray(T, dtype=np.float64)
    u = g.point @ T[:3, :3].T + T[:3, 3] - c
    n = g.normal / np.linalg.norm(g.normal, axis=1, keepdims=True)
    psi = np.mod(g.roll, np.pi)
    if R is not None:
        psi = rotated_roll(n, psi, R)
        u, n = u @ R.T, n @ R.T
    return np.concatenate([u / c, n, psi[:, None] / np.pi, g.standoff[:, None] * d_scale], axis=1).astype(np.float32)


def feature_point(f):
    """The normalised grid coordinates (u − c)/c ∈ [−1, 1]³ of encoded grasps f [..., 8] (where the network
    samples its feature maps)."""
    return f[..., _P]


def feature_axes(f: torch.Tensor) -> torch.Tensor:
    """The gripper axes (x_g, y_g, z_g) as columns [..., 3, 3] of encoded grasps f [..., 8] (torch), in the
    grid's frame: :func:`gripper_rotation` of the feature's normal and roll ψ = π·f_ψ (:func:`tangent_frame`'s
    arithmetic; the roll is mod π, and a parallel gripper's pose is the same under ψ → ψ + π)."""
    n = f[..., _N] / f[..., _N].norm(dim=-1, keepdim=True).clamp_min(1e-9)
    ez, ex = n.new_tensor([0.0, 0.0, 1.0]), n.new_tensor([1.0, 0.0, 0.0])
    helper = torch.where(n[..., 2:3].abs() < 0.9, ez, ex)
    t1 = torch.linalg.cross(n, helper)
    t1 = t1 / t1.norm(dim=-1, keepdim=True)
    t2 = torch.linalg.cross(n, t1)
    psi = f[..., _PSI : _PSI + 1] * torch.pi
    y = torch.cos(psi) * t1 + torch.sin(psi) * t2
    z = -n
    return torch.stack([torch.linalg.cross(y, z), y, z], dim=-1)


@dataclass(frozen=True)
class SearchBox:
    """BO's unit cube over the grasps of one object, u = (u_p, u_n, u_ψ, u_d) ∈ [0, 1]⁸:

        u_p = (p − lo)/(hi − lo)  (the object's box),   u_n = (n + 1)/2,
        u_ψ = (ψ − ψ_lo)/(ψ_hi − ψ_lo),   u_d = (d − d_lo)/(d_hi − d_lo)  (the space's ranges).

    The first ``SURFACE`` coordinates (p, n) are a candidate's (BO's :class:`~bakgrasp.bo.domains.
    CandidateDomain` snaps them to one), the last ``CONTINUOUS`` (ψ, d) move freely."""

    lo: np.ndarray
    hi: np.ndarray
    roll_range: tuple[float, float]
    standoff_range: tuple[float, float]
    SURFACE = 6
    CONTINUOUS = 2

    @classmethod
    def of(cls, lo: np.ndarray, hi: np.ndarray, space: GraspSpace) -> "SearchBox":
        return cls(np.asarray(lo, np.float64), np.asarray(hi, np.float64), space.roll_range, space.standoff_range)

    def bounds(self) -> np.ndarray:
        """[2, 8] the box of x = (p, n, ψ, d) in the stored layout (what u ∈ [0, 1]⁸ maps onto)."""
        return np.array(
            [
                [*self.lo, -1, -1, -1, self.roll_range[0], self.standoff_range[0]],
                [*self.hi, 1, 1, 1, self.roll_range[1], self.standoff_range[1]],
            ],
            dtype=np.float64,
        )

    def surface_unit(self, g: Grasps) -> np.ndarray:
        """[N, 6] (u_p, u_n) clipped to [0, 1]."""
        return np.concatenate([(g.point - self.lo) / (self.hi - self.lo), (g.normal + 1) / 2], axis=1).clip(0, 1)

    def continuous_unit(self, g: Grasps) -> np.ndarray:
        """[N, 2] (u_ψ, u_d) clipped to [0, 1]."""
        (r0, r1), (d0, d1) = self.roll_range, self.standoff_range
        return np.clip(np.stack([(g.roll - r0) / (r1 - r0), (g.standoff - d0) / (d1 - d0)], axis=1), 0, 1)

    def with_continuous(self, g: Grasps, u: np.ndarray) -> Grasps:
        """``g`` with ψ and d taken from the continuous part of u [N, 8] (its (p, n) kept exactly)."""
        u = np.atleast_2d(u)
        (r0, r1), (d0, d1) = self.roll_range, self.standoff_range
        return g.replace(roll=r0 + u[:, self.SURFACE] * (r1 - r0), standoff=d0 + u[:, self.SURFACE + 1] * (d1 - d0))

    def set_standoff(self, u: np.ndarray, d: float) -> np.ndarray:
        """A copy of u [8] whose u_d is that of standoff ``d`` (clipped)."""
        d0, d1 = self.standoff_range
        out = np.array(u, dtype=np.float64, copy=True)
        out[self.SURFACE + 1] = np.clip((d - d0) / (d1 - d0), 0, 1)
        return out
