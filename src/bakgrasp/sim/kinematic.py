"""Contact-accurate kinematic grasping with ray batches: the fast path of the simulation.

For every grasp (p, n, ψ, d), with the fingers fully open:

1. **approach** — the gripper starts with its palm front at p + n·s_max (z_g = −n, rolled by ψ) and moves
   along −n.  Rays along −n from points on every surface facing the object (palm front face, fingertips)
   give the distance each would travel before touching the object; the smallest is where the gripper
   first touches: palm offset s_c = s_max − min travel.  If the palm stops more than a finger length (plus
   ``block_tol``) short of p, the target point cannot even be reached by the fingertips: **collision**.
2. **back off** by the standoff: s_f = s_c + d.
3. **close** — each finger moves along its closing direction until its pad touches the object or the
   joint limit: rays from a 3 × 5 grid on each inner pad face, finger position q = min hit distance.
4. **outcome** — both fingers in contact: **grasp**; one: **one finger**; none: **no contact**.  The
   contact patch of a finger is every pad ray that hits within ``patch_tol`` of the finger's first hit.

Costs ~40 rays per grasp (29 approach rays once per (p, n, ψ), 2 × 15 pad rays), in ``rayTestBatch``
chunks of 8,192.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grasps import gripper_rotation, to_world
from .gripper import GripperSpec
from .world import SimWorld

OUTCOMES = ("collision", "no_contact", "one_finger", "grasp")
COLLISION, NO_CONTACT, ONE_FINGER, GRASP = range(4)


@dataclass
class ClosingResult:
    outcome: np.ndarray  # int8 [N]
    q: np.ndarray  # [N, 2] finger joint positions at the end of closing
    palm_offset: np.ndarray  # [N] s_f: palm front distance from p along n while closing
    contact_points: np.ndarray  # [N, 2, K, 3] pad-ray hit points (NaN where not in the patch)
    contact_normals: np.ndarray  # [N, 2, K, 3] outward surface normals at the contacts
    contact_mask: np.ndarray  # bool [N, 2, K]


def approach_offsets(spec: GripperSpec, p: np.ndarray, R: np.ndarray, surface: np.ndarray,
                     chunk: int = 256) -> np.ndarray:
    """Palm offset s_c at first contact for each pose (p [N,3], R [N,3,3]) against surface points [M,3].

    In the gripper frame at palm offset s the palm's front face is the plane z = −s over the palm's
    footprint and each fingertip is at z = L_f − s over its finger's footprint; an object point u in a
    footprint is touched at s = −u_z (palm) or s = L_f − u_z (finger).  The first touch is the largest.
    Exact for the given points (the mesh vertices plus dense surface samples), so thin features between
    ray columns are not missed.
    """
    hx, hy = spec.palm_height / 2, spec.palm_width / 2
    fx = spec.finger_width / 2
    y_in, y_out = spec.opening / 2, spec.opening / 2 + spec.finger_thickness
    out = np.empty(len(p))
    for i in range(0, len(p), chunk):
        u = np.einsum("mj,njk->nmk", surface, R[i:i + chunk]) - np.einsum("nj,njk->nk", p[i:i + chunk],
                                                                              R[i:i + chunk])[:, None, :]
        ax, ay, z = np.abs(u[..., 0]), np.abs(u[..., 1]), u[..., 2]
        palm = (ax <= hx) & (ay <= hy)
        finger = (ax <= fx) & (ay >= y_in) & (ay <= y_out)
        s_palm = np.where(palm, -z, -np.inf).max(axis=1)
        s_finger = np.where(finger, spec.finger_length - z, -np.inf).max(axis=1)
        out[i:i + chunk] = np.maximum(np.maximum(s_palm, s_finger), 0.0)
    return out


def close_kinematic(world: SimWorld, spec: GripperSpec, grasps: np.ndarray, radius: float,
                    pad_grid: tuple[int, int] = (3, 5), block_tol: float = 0.005,
                    patch_tol: float = 0.0015, surface: np.ndarray | None = None,
                    surface_normals: np.ndarray | None = None) -> ClosingResult:
    """Kinematic approach + closing of ``grasps`` [N, 8] on the object loaded in ``world``.

    ``surface`` [M, 3] (mesh vertices + dense surface samples) adds the exact point-footprint test of
    :func:`approach_offsets` to the approach rays (object points hitting gripper faces, besides gripper
    points hitting object faces); with their outward ``surface_normals`` the fingers close by the same
    kind of test (:func:`close_footprint`) instead of pad rays.
    """
    N = len(grasps)
    p, n, psi, d = grasps[:, 0:3], grasps[:, 3:6], grasps[:, 6], grasps[:, 7]
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    R = gripper_rotation(n, psi)
    s_max = 2.0 * radius + spec.finger_length + 0.01

    # 1. approach (the standoff does not change where the gripper first touches: once per (p, n, ψ))
    key = np.concatenate([p, n, psi[:, None]], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    first = np.zeros(len(uniq), dtype=np.int64)
    first[inv[::-1]] = np.arange(N)[::-1]  # the first grasp of each (p, n, ψ)
    pu, nu, Ru = p[first], n[first], R[first]
    # gripper points hitting object faces: rays along the approach from the gripper's front faces
    front = spec.front_points(**({} if surface is None else {"n_tip": (5, 3)}))
    origins = to_world(Ru, pu + nu * s_max, front)  # [U, F, 3]
    dirs = np.broadcast_to(Ru[:, None, :, 2], origins.shape)
    travel, _, _ = world.ray_batch(origins, dirs, s_max + spec.finger_length, points=False)
    travel = travel.reshape(len(pu), -1).min(axis=1)
    s_u = s_max - np.minimum(travel, s_max + spec.finger_length)
    if surface is not None:  # object points hitting gripper faces: exact footprint test
        s_u = np.maximum(s_u, approach_offsets(spec, pu, Ru, surface))
    s_c = s_u[inv]
    blocked = s_c > spec.finger_length + block_tol

    # 2. back off, 3. close
    s_f = s_c + d
    if surface is not None and surface_normals is not None:
        q, cpts, cnrm, mask = close_footprint(spec, p, n, R, s_f, blocked, surface, surface_normals,
                                              patch_tol=patch_tol)
        return _result(blocked, q, s_f, cpts, cnrm, mask)
    palm = p + n * s_f[:, None]
    grid = spec.pad_grid(*pad_grid)  # [K, 2] (x, z) on a pad
    K = len(grid)
    q = np.full((N, 2), spec.stroke)
    cpts = np.full((N, 2, K, 3), np.nan)
    cnrm = np.full((N, 2, K, 3), np.nan)
    mask = np.zeros((N, 2, K), dtype=bool)
    for f in (0, 1):
        y0 = float(spec.pad_y(f, 0.0))
        local = np.stack([grid[:, 0], np.full(K, y0), grid[:, 1]], axis=1)
        o = to_world(R, palm, local)
        close_dir = -np.sign(y0) * R[:, :, 1]  # towards the centre line
        dist, hit, nrm = world.ray_batch(o, np.broadcast_to(close_dir[:, None, :], o.shape), spec.stroke)
        dist, hit, nrm = dist.reshape(N, K), hit.reshape(N, K, 3), nrm.reshape(N, K, 3)
        first = dist.min(axis=1)
        touched = np.isfinite(first) & ~blocked
        q[touched, f] = first[touched]
        m = touched[:, None] & (dist <= first[:, None] + patch_tol)
        # outward normal: the side of the surface the ray came from
        flip = np.einsum("nkj,nj->nk", nrm, close_dir) > 0
        nrm = np.where(flip[..., None], -nrm, nrm)
        mask[:, f] = m
        cpts[:, f] = np.where(m[..., None], hit, np.nan)
        cnrm[:, f] = np.where(m[..., None], nrm, np.nan)
    return _result(blocked, q, s_f, cpts, cnrm, mask)


def _result(blocked, q, s_f, cpts, cnrm, mask) -> ClosingResult:
    contacts = mask.any(axis=2)
    outcome = np.where(contacts.all(axis=1), GRASP, np.where(contacts.any(axis=1), ONE_FINGER, NO_CONTACT))
    outcome = np.where(blocked, COLLISION, outcome).astype(np.int8)
    q = q.copy()
    q[blocked] = 0.0
    return ClosingResult(outcome, q, s_f, cpts, cnrm, mask)


def close_footprint(spec: GripperSpec, p: np.ndarray, n: np.ndarray, R: np.ndarray, s_f: np.ndarray,
                    blocked: np.ndarray, surface: np.ndarray, normals: np.ndarray, patch_tol: float = 0.0015,
                    K: int = 16, tip_eps: float = 2e-4):
    """Closing by an exact test on object points: finger f touches the points inside its x–z footprint
    (strictly below the fingertip plane by ``tip_eps``, so a face the tips merely rest on does not count)
    whose outward normal faces the finger; q_f = opening/2 − the largest outward y among them.  The contact
    patch is the K points nearest the first touch within ``patch_tol``."""
    N = len(p)
    q = np.full((N, 2), spec.stroke)
    cpts = np.full((N, 2, K, 3), np.nan)
    cnrm = np.full((N, 2, K, 3), np.nan)
    mask = np.zeros((N, 2, K), dtype=bool)
    reach = float(np.hypot(spec.finger_width / 2, spec.opening / 2)) + 1e-3
    fx, o2 = spec.finger_width / 2, spec.opening / 2
    # candidates per surface point p: object points within reach of the approach line (shared by ψ, d)
    key = np.concatenate([p, n], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    near: list[np.ndarray] = []
    for k in range(len(uniq)):
        rel = surface - uniq[k, :3]
        along = rel @ uniq[k, 3:]
        off2 = (rel * rel).sum(1) - along ** 2
        near.append(np.nonzero(off2 <= reach * reach)[0])
    for i in range(N):
        if blocked[i]:
            continue
        idx = near[inv[i]]
        if len(idx) == 0:
            continue
        u = (surface[idx] - p[i]) @ R[i]
        un = normals[idx] @ R[i]
        z = u[:, 2]
        inz = (np.abs(u[:, 0]) <= fx) & (z > -s_f[i]) & (z < -s_f[i] + spec.finger_length - tip_eps)
        for f, sign in ((0, 1.0), (1, -1.0)):
            yy = sign * u[:, 1]  # along the finger's outward axis
            cand = inz & (yy <= o2 + 1e-9) & (yy >= o2 - spec.stroke) & (sign * un[:, 1] > 0.5)
            if not cand.any():
                continue
            qi = o2 - yy[cand]
            q[i, f] = qi.min()
            sel = np.nonzero(qi <= q[i, f] + patch_tol)[0]
            sel = sel[np.argsort(qi[sel], kind="stable")[:K]]
            pts_i = surface[idx][cand][sel]
            cpts[i, f, :len(sel)] = pts_i
            cnrm[i, f, :len(sel)] = normals[idx][cand][sel]
            mask[i, f, :len(sel)] = True
    return q, cpts, cnrm, mask
