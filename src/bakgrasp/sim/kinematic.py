"""Contact-exact kinematic grasping: the fast path of the simulation.

For every grasp (p, n, ψ, d), with the fingers fully open, in the gripper frame (z_g = −n rolled by ψ):

1. **approach** — the gripper starts with its palm front at p + n·s_max and moves along −n.  Each link
   (palm, two fingers) is a box whose leading face sweeps a prism; :func:`bakgrasp.sim.sweep.prism_max`
   gives, exactly for the triangle mesh, where each link first touches: palm offset s_c.  If the palm stops
   more than a finger length (plus ``block_tol``) short of p the target cannot be reached: **collision**.
2. **back off** by the standoff: s_f = s_c + d.
3. **close** — each finger's pad face sweeps along its closing direction over the pad rectangle; the exact
   first touch within the stroke gives the joint position q (the limit when nothing is met).  A finger is
   in contact when a triangle whose outward normal faces the pad (within 60°) is within ``touch_tol`` of
   where it stopped — the same rule the physics reference applies to its contact points.
4. **outcome** — both fingers in contact: **grasp**; one: **one finger**; none: **no contact**.

The contact patch of a finger (for ξ1, ξ2 and part labels) is the exact first-touch point plus every ray
of a 3 × 5 grid on the pad that hits within ``patch_tol`` of it (``rayTestBatch`` in chunks ≤ 8,192).
Only triangles whose bounding box meets a footprint are tested.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grasp import Grasps, to_world
from ..schema import GripperSpec
from . import gripper
from .sweep import prism_max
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


def close_kinematic(
    world: SimWorld,
    spec: GripperSpec,
    grasps: np.ndarray,
    radius: float,
    pad_grid: tuple[int, int] = (3, 5),
    block_tol: float = 0.005,
    patch_tol: float = 0.0015,
    touch_tol: float = 1e-3,
    chunk: int = 64,
) -> ClosingResult:
    """Kinematic approach + closing of ``grasps`` [N, 8] on the object loaded in ``world`` (module docstring)."""
    N = len(grasps)
    G = Grasps.from_array(grasps)
    p, n, psi, d = G.point, G.unit_normals(), G.roll, G.standoff
    R = G.rotations()
    tris, normals = world.triangles, world.face_normals
    verts, faces = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    faces = faces.reshape(-1, 3)
    T = len(tris)
    o2, L, fx = spec.opening / 2, spec.finger_length, spec.finger_width / 2
    eps = 2e-4  # faces the palm front or the fingertips merely rest on are not pad contacts

    # the standoff does not change the frame: local coordinates once per (p, n, ψ)
    key = np.concatenate([p, n, psi[:, None]], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    order = np.argsort(inv, kind="stable")
    bounds = np.searchsorted(inv[order], np.arange(len(uniq) + 1))
    s_c = np.zeros(N)
    q = np.full((N, 2), spec.stroke)
    touched = np.zeros((N, 2), dtype=bool)
    first = np.full((N, 2, 3), np.nan)
    first_n = np.full((N, 2, 3), np.nan)
    links = [
        ((-spec.palm_height / 2, -spec.palm_width / 2), (spec.palm_height / 2, spec.palm_width / 2), 0.0),
        ((-fx, o2), (fx, o2 + spec.finger_thickness), L),
        ((-fx, -o2 - spec.finger_thickness), (fx, -o2), L),
    ]
    for u0 in range(0, len(uniq), chunk):
        u1 = min(u0 + chunk, len(uniq))
        rows = order[bounds[u0] : bounds[u1]]  # grasps of these poses
        Ru = R[rows[np.searchsorted(inv[rows], np.arange(u0, u1))]]  # one rotation per pose
        lv = np.matmul(Ru.transpose(0, 2, 1), (verts[None] - uniq[u0:u1, None, :3]).transpose(0, 2, 1))  # [U, 3, V]
        C = [[lv[:, c, faces[:, i]] for i in range(3)] for c in range(3)]  # C[coord][corner]: [U, T]
        mn = [np.minimum(np.minimum(*C[c][:2]), C[c][2]) for c in range(3)]
        mx = [np.maximum(np.maximum(*C[c][:2]), C[c][2]) for c in range(3)]
        ny = Ru[:, :, 1] @ normals.T  # outward normals' closing-axis component
        # 1. approach along +z: a link's leading face at z = L_link − s touches u at s = L_link − u_z
        s_u = np.zeros(u1 - u0)
        for lo, hi, tip in links:
            ok = (mx[0] >= lo[0]) & (mn[0] <= hi[0]) & (mx[1] >= lo[1]) & (mn[1] <= hi[1])
            inside = (mn[0] >= lo[0]) & (mx[0] <= hi[0]) & (mn[1] >= lo[1]) & (mx[1] <= hi[1])
            s_u = np.maximum(s_u, np.where(inside, tip - mn[2], -np.inf).max(axis=1))  # whole triangle in
            ui, ti = np.nonzero(ok & ~inside)
            if len(ui):
                ab = np.stack(
                    [np.stack([C[0][i][ui, ti], C[1][i][ui, ti], tip - C[2][i][ui, ti]], -1) for i in range(3)], axis=1
                )
                h, _ = prism_max(ab, lo, hi)
                np.maximum.at(s_u, ui, h)
        k = inv[rows] - u0  # pose of each grasp within the chunk
        s_c[rows] = s_u[k]
        # 3. closing: finger f moves along sign·y; coordinates (x, z, sign·y), pad rectangle over x × z
        s_f = s_u[k] + d[rows]
        zlo, zhi = -s_f + eps, -s_f + L - eps
        lo = np.stack([np.full(len(rows), -fx), zlo], axis=1)
        hi = np.stack([np.full(len(rows), fx), zhi], axis=1)
        x_ok = (mx[0] >= -fx) & (mn[0] <= fx)
        for f, sign in ((0, 1.0), (1, -1.0)):
            h_mn, h_mx = (mn[1], mx[1]) if sign > 0 else (-mx[1], -mn[1])
            pose_ok = x_ok & (h_mx >= o2 - spec.stroke) & (h_mn <= o2 + touch_tol)
            ok = pose_ok[k] & (mx[2][k] >= zlo[:, None]) & (mn[2][k] <= zhi[:, None])
            gi, ti = np.nonzero(ok)
            hv = np.full((len(rows), T), -np.inf)
            pts = np.zeros((len(rows), T, 3))
            if len(gi):
                ui = k[gi]
                ab = np.stack(
                    [np.stack([C[0][i][ui, ti], C[2][i][ui, ti], sign * C[1][i][ui, ti]], -1) for i in range(3)], axis=1
                )
                h, arg = prism_max(ab, lo[gi], hi[gi])
                h = np.where(h > o2 + touch_tol, -np.inf, h)  # beyond the pad: outside the gripper
                hv[gi, ti], pts[gi, ti] = h, arg
            stop = hv.max(axis=1)
            reach = stop >= o2 - spec.stroke
            facing = (sign * ny[k] > 0.5) & (hv >= stop[:, None] - touch_tol)
            j = np.where(facing, hv, -np.inf).argmax(axis=1)
            t_ok = reach & facing.any(axis=1)
            q[rows[reach], f] = np.clip(o2 - stop[reach], 0.0, spec.stroke)
            g = rows[t_ok]
            touched[g, f] = True
            a = pts[np.nonzero(t_ok)[0], j[t_ok]]  # (x, z, sign·y) → gripper frame → world
            local = np.stack([a[:, 0], sign * a[:, 2], a[:, 1]], axis=1)
            first[g, f] = p[g] + np.einsum("nij,nj->ni", R[g], local)
            first_n[g, f] = normals[j[t_ok]]
    blocked = s_c > spec.finger_length + block_tol
    s_f = s_c + d
    touched &= ~blocked[:, None]

    # contact patches: the exact first touch + pad rays that hit within patch_tol of it
    palm = p + n * s_f[:, None]
    grid = gripper.pad_grid(spec, *pad_grid)  # [K, 2] (x, z) on a pad
    K = len(grid) + 1
    cpts = np.full((N, 2, K, 3), np.nan)
    cnrm = np.full((N, 2, K, 3), np.nan)
    mask = np.zeros((N, 2, K), dtype=bool)
    for f in (0, 1):
        mask[:, f, 0], cpts[:, f, 0], cnrm[:, f, 0] = touched[:, f], first[:, f], first_n[:, f]
        g = np.nonzero(touched[:, f])[0]  # rays only where the finger touches
        if not len(g):
            continue
        y0 = float(gripper.pad_y(spec, f, 0.0))
        local = np.stack([grid[:, 0], np.full(len(grid), y0), grid[:, 1]], axis=1)
        o = to_world(R[g], palm[g], local)
        close_dir = -np.sign(y0) * R[g, :, 1]  # towards the centre line
        reach = np.repeat(q[g, f] + patch_tol, len(grid))
        dist, hit, nrm = world.ray_batch(o, np.broadcast_to(close_dir[:, None, :], o.shape), reach)
        dist, hit, nrm = dist.reshape(len(g), -1), hit.reshape(len(g), -1, 3), nrm.reshape(len(g), -1, 3)
        m = np.isfinite(dist)
        flip = np.einsum("nkj,nj->nk", nrm, close_dir) > 0  # outward: the side the ray came from
        nrm = np.where(flip[..., None], -nrm, nrm)
        mask[g, f, 1:] = m
        cpts[g, f, 1:] = np.where(m[..., None], hit, np.nan)
        cnrm[g, f, 1:] = np.where(m[..., None], nrm, np.nan)
    return _result(blocked, q, s_f, cpts, cnrm, mask)


def _result(blocked, q, s_f, cpts, cnrm, mask) -> ClosingResult:
    contacts = mask.any(axis=2)
    outcome = np.where(contacts.all(axis=1), GRASP, np.where(contacts.any(axis=1), ONE_FINGER, NO_CONTACT))
    outcome = np.where(blocked, COLLISION, outcome).astype(np.int8)
    q = q.copy()
    q[blocked] = 0.0
    return ClosingResult(outcome, q, s_f, cpts, cnrm, mask)
