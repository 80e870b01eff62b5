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
Only triangles whose bounding box meets a footprint are tested, and of those only the ones that could
still move the first contact (a bound from the triangles wholly inside the footprint; exact).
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
    normals, verts, faces = world.face_normals, world.unique_vertices, world.vertex_faces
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
        s_u = _approach(C, mn, mx, links)
        k = inv[rows] - u0  # pose of each grasp within the chunk
        s_c[rows] = s_u[k]
        # 3. closing: finger f moves along sign·y; coordinates (x, z, sign·y), pad rectangle over x × z
        s_f = s_u[k] + d[rows]
        zlo, zhi = -s_f + eps, -s_f + L - eps
        for f, sign in ((0, 1.0), (1, -1.0)):
            stop, gi, ti, a = _pad_contact(C, mn, mx, ny, k, zlo, zhi, sign, spec, touch_tol)
            reach = stop >= o2 - spec.stroke
            q[rows[reach], f] = np.clip(o2 - stop[reach], 0.0, spec.stroke)
            t_ok = reach[gi]
            g = rows[gi[t_ok]]
            touched[g, f] = True
            a = a[t_ok]  # (x, z, sign·y) → gripper frame → world
            local = np.stack([a[:, 0], sign * a[:, 2], a[:, 1]], axis=1)
            first[g, f] = p[g] + np.einsum("nij,nj->ni", R[g], local)
            first_n[g, f] = normals[ti[t_ok]]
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


def _approach(C, mn, mx, links) -> np.ndarray:
    """[U] palm offsets s of first contact: each link (footprint lo–hi, leading face at z = tip − s) moving
    along +z touches triangle u at s = tip − u_z; a triangle wholly inside a footprint meets it at its lowest
    z; a crossing one at :func:`prism_max`'s, computed only where its lowest z could pass the contact
    found so far (exact; 1e-9 covers prism_max's rounding)."""
    s_u = np.zeros(len(C[0][0]))
    crossing = []
    for lo, hi, tip in links:
        ok = (mx[0] >= lo[0]) & (mn[0] <= hi[0]) & (mx[1] >= lo[1]) & (mn[1] <= hi[1])
        inside = (mn[0] >= lo[0]) & (mx[0] <= hi[0]) & (mn[1] >= lo[1]) & (mx[1] <= hi[1])
        s_u = np.maximum(s_u, np.where(inside, tip - mn[2], -np.inf).max(axis=1))
        crossing.append(ok & ~inside)
    for (lo, hi, tip), cross in zip(links, crossing):
        ui, ti = np.nonzero(cross & (tip - mn[2] + 1e-9 > s_u[:, None]))
        if len(ui):
            corners = [np.stack([C[0][i][ui, ti], C[1][i][ui, ti], tip - C[2][i][ui, ti]], -1) for i in range(3)]
            ab = np.stack(corners, axis=1)
            np.maximum.at(s_u, ui, prism_max(ab, lo, hi)[0])
    return s_u


def _pad_contact(C, mn, mx, ny, k, zlo, zhi, sign, spec, touch_tol):
    """One finger's closing for the grasps of a chunk (``k``: each one's pose; its pad spans x ∈ ±w/2,
    z ∈ [zlo, zhi]; it moves along sign·y): (stop [G] — the largest sign·y any triangle reaches on the pad
    (−inf: none), and for each grasp with a touching triangle — one whose outward normal faces the pad
    within 60° and that lies within ``touch_tol`` of the stop, the highest, then the lowest index — its
    grasp, triangle and first-touch point in (x, z, sign·y)).  The (grasp, triangle) pairs are sparse;
    a pair whose highest corner is more than ``touch_tol`` below a triangle wholly on the pad cannot
    decide either and is skipped (exact)."""
    o2, fx = spec.opening / 2, spec.finger_width / 2
    h_mn, h_mx = (mn[1], mx[1]) if sign > 0 else (-mx[1], -mn[1])
    pu, ti = np.nonzero((mx[0] >= -fx) & (mn[0] <= fx) & (h_mx >= o2 - spec.stroke) & (h_mn <= o2 + touch_tol))
    starts = np.searchsorted(k, np.arange(len(C[0][0]) + 1))  # the grasps of pose u: starts[u]:starts[u+1]
    rep = starts[pu + 1] - starts[pu]
    gi = np.repeat(starts[pu], rep) + np.arange(rep.sum()) - np.repeat(np.cumsum(rep) - rep, rep)
    pu, ti = np.repeat(pu, rep), np.repeat(ti, rep)
    z_in = (mx[2][pu, ti] >= zlo[gi]) & (mn[2][pu, ti] <= zhi[gi])
    gi, pu, ti = gi[z_in], pu[z_in], ti[z_in]
    top = h_mx[pu, ti]
    whole = (mn[0][pu, ti] >= -fx) & (mx[0][pu, ti] <= fx) & (mn[2][pu, ti] >= zlo[gi]) & (mx[2][pu, ti] <= zhi[gi])
    seed = whole & (top <= o2 + touch_tol - 1e-9)  # wholly on the pad, and not beyond it
    bound = np.full(len(k), -np.inf)
    np.maximum.at(bound, gi[seed], top[seed])
    live = top + 1e-9 >= bound[gi] - touch_tol
    gi, pu, ti = gi[live], pu[live], ti[live]
    ab = np.stack([np.stack([C[0][i][pu, ti], C[2][i][pu, ti], sign * C[1][i][pu, ti]], -1) for i in range(3)], 1)
    h, arg = prism_max(ab, np.stack([np.full(len(gi), -fx), zlo[gi]], 1), np.stack([np.full(len(gi), fx), zhi[gi]], 1))
    h = np.where(h > o2 + touch_tol, -np.inf, h)  # beyond the pad: outside the gripper
    stop = np.full(len(k), -np.inf)
    np.maximum.at(stop, gi, h)
    facing = np.nonzero((sign * ny[pu, ti] > 0.5) & (h >= stop[gi] - touch_tol) & np.isfinite(h))[0]
    order = facing[np.lexsort((ti[facing], -h[facing], gi[facing]))]
    best = order[np.r_[True, gi[order][1:] != gi[order][:-1]]] if len(order) else order
    return stop, gi[best], ti[best], arg[best]


def _result(blocked, q, s_f, cpts, cnrm, mask) -> ClosingResult:
    contacts = mask.any(axis=2)
    outcome = np.where(contacts.all(axis=1), GRASP, np.where(contacts.any(axis=1), ONE_FINGER, NO_CONTACT))
    outcome = np.where(blocked, COLLISION, outcome).astype(np.int8)
    q = q.copy()
    q[blocked] = 0.0
    return ClosingResult(outcome, q, s_f, cpts, cnrm, mask)
