"""Exact first contact of a translating box with a triangle mesh, vectorised in numpy.

A gripper link is a box moving along one of its axes; its leading face sweeps a prism whose cross-section is
the face's rectangle (the *footprint*).  Write every triangle in coordinates (a, b, h): (a, b) across the
motion and h the signed position along it (larger h = met earlier).  The link's leading face first touches
the triangle at

    h* = max { h(u) : u ∈ triangle, lo ≤ (a, b)(u) ≤ hi }

— a linear function over a convex polygon (the triangle clipped to the footprint), so the maximum is at one
of the polygon's vertices: a triangle vertex inside the footprint, a triangle edge crossing a footprint side,
or a footprint corner inside the triangle's projection (a ray from the corner along the motion).  Checking
those 3 + 12 + 4 candidates is exact, for any mesh, including edge–edge contacts that ray grids and point
samples miss.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def prism_max(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle (``tri`` [T, 3 vertices, (a, b, h)], footprint ``lo``/``hi`` [T, 2] or [2]): the largest h
    over the triangle's part inside lo ≤ (a, b) ≤ hi (−inf when none) and the point [T, 3] attaining it."""
    T = len(tri)
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (T, 2))
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (T, 2))

    def within(x: np.ndarray, c: int) -> np.ndarray:  # x [T, k]: coordinate c inside [lo, hi]
        return (x >= lo[:, c : c + 1] - _EPS) & (x <= hi[:, c : c + 1] + _EPS)

    cands = [tri]  # vertices inside
    oks = [within(tri[..., 0], 0) & within(tri[..., 1], 1)]
    P, D = tri, np.roll(tri, -1, axis=1) - tri  # edges P + t·D, t ∈ [0, 1]
    for c in (0, 1):
        den = D[..., c]
        nz = np.abs(den) > _EPS
        safe = np.where(nz, den, 1.0)
        for bound in (lo[:, c : c + 1], hi[:, c : c + 1]):
            t = (bound - P[..., c]) / safe
            X = P + t[..., None] * D
            cands.append(X)
            oks.append(nz & (t >= 0.0) & (t <= 1.0) & within(X[..., 1 - c], 1 - c))
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    good = np.abs(det) > _EPS
    det = np.where(good, det, 1.0)
    ca = np.stack([lo[:, 0], lo[:, 0], hi[:, 0], hi[:, 0]], axis=1)  # the four footprint corners [T, 4]
    cb = np.stack([lo[:, 1], hi[:, 1], lo[:, 1], hi[:, 1]], axis=1)
    wa, wb = ca - tri[:, :1, 0], cb - tri[:, :1, 1]
    s = (wa * e2[:, None, 1] - wb * e2[:, None, 0]) / det[:, None]
    t = (e1[:, None, 0] * wb - e1[:, None, 1] * wa) / det[:, None]
    cands.append(np.stack([ca, cb, tri[:, :1, 2] + s * e1[:, None, 2] + t * e2[:, None, 2]], axis=-1))
    oks.append(good[:, None] & (s >= -_EPS) & (t >= -_EPS) & (s + t <= 1.0 + _EPS))
    pts = np.concatenate(cands, axis=1)  # [T, 19, 3]
    v = np.where(np.concatenate(oks, axis=1), pts[..., 2], -np.inf)
    j = v.argmax(axis=1)
    rows = np.arange(T)
    return v[rows, j], pts[rows, j]
