"""Grasp stability metrics ξ1–ξ3 as pure functions of contacts (no simulator needed).

All three lie in [0, 1] and are 0 for any outcome other than a grasp (both fingers in contact); the
simulation stage calls them with ``ok = outcome == GRASP``.  Formulas, sources and normalisation are in
docs/metrics.md.

ξ1 — Grasp Isotropy Index (Kim, Oh, Yi, Suh 2001): σ_min(G)/σ_max(G) of the grasp matrix G (6 × 4k)
    built from k soft-finger contacts.  Contact i at c_i (relative to the centre of mass) with inward
    normal n_i and tangents t_i¹, t_i² contributes the unit wrenches
        [n; (c×n)/L], [t¹; (c×t¹)/L], [t²; (c×t²)/L], [0; n]
    (normal force, two friction directions, torsion about the normal).  Torques are divided by the
    characteristic length L (the object's largest CoM-to-surface distance) so G is dimensionless and the
    index does not change with the object's scale.  With point contacts only (no torsion column) two
    contacts can never resist torque about the line between them and the index would be identically 0.
ξ2 — distance from the centre of mass (Chinellato et al. 2005; Ponce & Faverjon 1995):
        1 − ‖mean_i c_i‖ / L, clipped to [0, 1].
ξ3 — grasp finger posture (Cornellà & Suárez 2005; Liu 2000): per finger 1 − |2 (q − q_min)/(q_max −
    q_min) − 1| (1 at mid-range, 0 at either limit), averaged over the fingers.
"""

from __future__ import annotations

import numpy as np

from ..grasp import tangent_frame


def grasp_matrix(points: np.ndarray, normals: np.ndarray, com: np.ndarray, length: float) -> np.ndarray:
    """G [..., 6, 4k] of k soft-finger contacts at ``points`` [..., k, 3] with inward ``normals``."""
    c = (np.asarray(points, dtype=np.float64) - np.asarray(com, dtype=np.float64)[..., None, :]) / float(length)
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    t1, t2 = tangent_frame(n)
    cols = []
    for f in (n, t1, t2):
        cols.append(np.concatenate([f, np.cross(c, f)], axis=-1))
    cols.append(np.concatenate([np.zeros_like(n), n], axis=-1))
    W = np.stack(cols, axis=-2)  # [..., k, 4, 6]
    W = W.reshape(*W.shape[:-3], -1, 6)  # [..., 4k, 6]
    return np.swapaxes(W, -1, -2)


def isotropy_index(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    length: float,
    ok: np.ndarray | bool = True,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """ξ1 = σ_min(G)/σ_max(G) per grasp (batched over leading dims); 0 where not ``ok``.

    ``weights`` [..., k] scale each contact's wrenches by √w (0 drops a padded contact), so a pad with
    many contacts can be given the same total weight as one with few.  Computed from the eigenvalues of
    G·diag(w)·Gᵀ (6 × 6), which equal the squared singular values of G·diag(√w).
    """
    p = np.nan_to_num(np.asarray(points, dtype=np.float64))
    nrm = np.asarray(normals, dtype=np.float64)
    w = np.ones(p.shape[:-1]) if weights is None else np.asarray(weights, dtype=np.float64)
    w = np.where(np.isfinite(nrm).all(-1), w, 0.0)
    nrm = np.where(np.isfinite(nrm), nrm, 0.0)
    nrm = np.where(np.linalg.norm(nrm, axis=-1, keepdims=True) > 0, nrm, np.array([0.0, 0.0, 1.0]))
    G = grasp_matrix(p, nrm, com, length)  # [..., 6, 4k]
    cw = np.repeat(w, 4, axis=-1)  # four wrench columns per contact
    M = np.einsum("...ic,...c,...jc->...ij", G, cw, G)
    lam = np.clip(np.linalg.eigvalsh(M), 0.0, None)
    xi = np.sqrt(lam[..., 0] / np.maximum(lam[..., -1], 1e-300))
    return np.where(ok, np.clip(xi, 0.0, 1.0), 0.0)


def com_distance_score(
    points: np.ndarray, com: np.ndarray, length: float, ok: np.ndarray | bool = True, weights: np.ndarray | None = None
) -> np.ndarray:
    """ξ2 = 1 − ‖centroid of contacts − CoM‖ / L, clipped; 0 where not ``ok``.  ``weights`` [..., k]
    mask padded contacts."""
    p = np.asarray(points, dtype=np.float64)
    if weights is None:
        centroid = p.mean(axis=-2)
    else:
        w = np.asarray(weights, dtype=np.float64)
        centroid = (p * w[..., None]).sum(-2) / np.maximum(w.sum(-1, keepdims=True), 1e-12)
    d = np.linalg.norm(centroid - np.asarray(com, dtype=np.float64), axis=-1)
    return np.where(ok, np.clip(1.0 - d / float(length), 0.0, 1.0), 0.0)


def finger_posture_score(q: np.ndarray, q_min: float, q_max: float, ok: np.ndarray | bool = True) -> np.ndarray:
    """ξ3 from finger joint positions q [..., fingers]: mean over fingers of 1 − |2(q−q_min)/(q_max−q_min) − 1|."""
    q = np.asarray(q, dtype=np.float64)
    x = 2.0 * (q - q_min) / (q_max - q_min) - 1.0
    score = np.clip(1.0 - np.abs(x), 0.0, 1.0).mean(axis=-1)
    return np.where(ok, score, 0.0)
