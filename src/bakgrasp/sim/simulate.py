"""One object's grasp table: the 4,500-grasp grid simulated, scored (ξ1–ξ3) and task-labelled.

Grasp table (``data/grasps/<object_id>.npz``, written atomically):

=====================  ==============  ====================================================
key                    dtype / shape   meaning
=====================  ==============  ====================================================
x                      float32 [N,8]   (p, n, ψ, d), object frame
point_face             int32 [N]       face of p
point_part             int16 [N]       part of p (−1 unlabelled)
outcome                int8 [N]        0 collision, 1 no contact, 2 one finger, 3 grasp
xi                     float32 [N,3]   ξ1 isotropy, ξ2 CoM distance, ξ3 finger posture (0 unless grasp)
q                      float32 [N,2]   finger joint positions at the end of closing
palm_offset            float32 [N]     palm front distance from p along n while closing
contact_centroid       float32 [N,2,3] per finger (NaN without contact)
contact_count          int16 [N,2]     pad rays in each finger's contact patch
contact_part           int16 [N,2]     most frequent part under each finger's patch (−1)
zeta                   int8 [N,6]      1 p on a suitable part, 0 unsuitable, −1 task masked
contact_unsuitable     int8 [N,6]      1 a contact touches a part the task must avoid, 0 no, −1 masked
settings_hash          str             sim + gripper params and simulation code that made the file
object_hash            str             the object file's params_hash
=====================  ==============  ====================================================
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .. import catalog
from ..grasp import grid, sample_surface
from ..objects.store import ObjectRecord
from ..schema import GraspSpace, GripperSpec, SimSettings
from .kinematic import GRASP, ClosingResult, close_kinematic
from .metrics import com_distance_score, finger_posture_score, isotropy_index
from .world import SimWorld


def part_lookup(mesh: trimesh.Trimesh, face_part: np.ndarray, n: int, seed: int):
    """A function mapping surface points [M,3] → part ids, by the nearest of ``n`` dense surface samples."""
    pts, fid = trimesh.sample.sample_surface(mesh, n, seed=int(seed) + 7919)
    tree = cKDTree(pts)
    parts = face_part[fid]

    def lookup(q: np.ndarray) -> np.ndarray:
        out = np.full(len(q), -1, dtype=np.int16)
        ok = np.isfinite(q).all(axis=1)
        if ok.any():
            _, idx = tree.query(q[ok])
            out[ok] = parts[idx]
        return out

    return lookup


def score(res: ClosingResult, spec: GripperSpec, length: float) -> np.ndarray:
    """[N, 3] ξ1–ξ3 from the closing result (each finger's patch weighs the same)."""
    ok = res.outcome == GRASP
    N, F, K = res.contact_mask.shape
    count = res.contact_mask.sum(axis=2, keepdims=True)
    w = np.where(res.contact_mask, 1.0 / np.maximum(count, 1), 0.0).reshape(N, F * K)
    pts = res.contact_points.reshape(N, F * K, 3)
    nrm_in = -res.contact_normals.reshape(N, F * K, 3)  # the force a finger applies points into the object
    com = np.zeros(3)
    xi1 = np.zeros(N)
    xi1[ok] = isotropy_index(pts[ok], nrm_in[ok], com, length, weights=w[ok])  # the costly one: grasps only
    xi2 = com_distance_score(np.nan_to_num(pts), com, length, ok=ok, weights=w)
    xi3 = finger_posture_score(res.q, 0.0, spec.stroke, ok=ok)
    return np.stack([xi1, xi2, xi3], axis=1)


def task_labels(
    category: str, point_part: np.ndarray, contact_parts: np.ndarray, labelled: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(ζ [N,6], contact_unsuitable [N,6]) with −1 for tasks that do not apply (or an unlabelled object)."""
    cat = catalog.get(category)
    N = len(point_part)
    zeta = np.full((N, len(catalog.TASKS)), -1, dtype=np.int8)
    bad = np.full((N, len(catalog.TASKS)), -1, dtype=np.int8)
    if not labelled:
        return zeta, bad
    for t in cat.tasks:
        j = catalog.TASK_INDEX[t]
        good_ids = [cat.part_id(p) for p in cat.suitable_parts(t)]
        avoid_ids = [cat.part_id(p) for p in cat.avoid[t]]
        zeta[:, j] = np.isin(point_part, good_ids)
        bad[:, j] = np.isin(contact_parts, avoid_ids).any(axis=1)
    return zeta, bad


def simulate_object(
    rec: ObjectRecord, spec: GripperSpec, st: SimSettings, space: GraspSpace, world: SimWorld
) -> dict[str, np.ndarray]:
    """The grasp table of one object (module docstring), on this process's PyBullet client."""
    mesh = rec.mesh
    pts, nrm, fid = sample_surface(mesh, space.points, seed=rec.seed ^ st.seed)
    x = grid(space, pts, nrm).array()
    point_face = np.repeat(fid, space.per_point)
    point_part = rec.face_part[point_face].astype(np.int16)
    radius = float(np.linalg.norm(rec.vertices, axis=1).max())
    world.load_object(rec.vertices, rec.faces)
    try:
        res = close_kinematic(
            world, spec, x, radius, pad_grid=st.pad_grid, block_tol=st.block_tol, patch_tol=st.patch_tol
        )
    finally:
        world.clear_object()
    xi = score(res, spec, radius)
    lookup = part_lookup(mesh, rec.face_part, st.label_samples, rec.seed)
    N, F, K = res.contact_mask.shape
    cparts = lookup(res.contact_points.reshape(-1, 3)).reshape(N, F * K)
    cparts = np.where(res.contact_mask.reshape(N, F * K), cparts, -1)
    zeta, bad = task_labels(rec.category, point_part, cparts, rec.labelled)
    count = res.contact_mask.sum(axis=2)
    summed = np.where(res.contact_mask[..., None], res.contact_points, 0.0).sum(axis=2)
    centroid = np.where(count[..., None] > 0, summed / np.maximum(count, 1)[..., None], np.nan)
    per_finger = cparts.reshape(N, F, K)
    majority = np.full((N, F), -1, dtype=np.int16)
    n_parts = len(rec.part_names)
    for f in range(F):
        pf = per_finger[:, f]
        hist = np.stack([(pf == k).sum(axis=1) for k in range(n_parts)], axis=1) if n_parts else np.zeros((N, 0))
        has = hist.sum(axis=1) > 0
        majority[has, f] = hist[has].argmax(axis=1)
    return dict(
        x=x.astype(np.float32),
        point_face=point_face.astype(np.int32),
        point_part=point_part,
        outcome=res.outcome,
        xi=xi.astype(np.float32),
        q=res.q.astype(np.float32),
        palm_offset=res.palm_offset.astype(np.float32),
        contact_centroid=centroid.astype(np.float32),
        contact_count=count.astype(np.int16),
        contact_part=majority,
        zeta=zeta,
        contact_unsuitable=bad,
    )
