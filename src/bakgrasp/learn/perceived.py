"""The perceived test set: the test objects as the robot sees them.

Each test object rests on the emulated cell's table in its dataset pose (its lowest point on the table,
centred), and is seen once by the emulate camera (the rendered depth image with the Kinect-like noise of
:mod:`bakgrasp.sim.camera`, seeded per object); the planner's perception reconstructs it (table plane,
cluster, height field, voxels) and makes the robot's candidates on the reconstruction
(:func:`bakgrasp.planner.perception.perceive_cloud`).  Each candidate takes the **true object's label**: the
part of the true surface point nearest its grasp point (``sim.label_samples`` dense samples, as the dataset's
labels are made), so ζ for task t is 1 where that part is suitable for t.  The network scores the
candidates on the perceived voxels.  The drop from the full-mesh evaluation of the same objects is the
perception part of the sim-to-real gap.  ξ needs a simulation of each candidate on the true object and is
not reported here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from .. import catalog
from ..grasp import Grasps
from ..objects.store import ObjectRecord
from ..pinhole import backproject, camera_pose
from ..planner.perception import PerceptionError, perceive_cloud, score
from ..sim.camera import add_noise, render
from ..sim.simulate import part_lookup, task_labels
from ..sim.world import BulletClient


def true_labels(rec: ObjectRecord, points: np.ndarray, samples: int) -> np.ndarray:
    """ζ [N, 6] of points in the true object's frame: the part of the nearest of ``samples`` dense surface
    samples (the dataset's own labelling rule), suitable or not for each task (−1 where it does not apply)."""
    mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    parts = part_lookup(mesh, rec.face_part, samples, rec.seed)(np.asarray(points, np.float64))
    return task_labels(rec.category, parts, np.full((len(parts), 1), -1), rec.labelled)[0]


def depth_on_table(vertices: np.ndarray, faces: np.ndarray, cam) -> np.ndarray:
    """The camera's noise-free depth image [H, W] (m) of a mesh (world frame) on the cell's table (a
    1.4 × 1.0 m slab with its top at z = 0); :func:`render_resting` places an object first."""
    with BulletClient() as client:
        p, cid = client.p, client.cid
        box = dict(halfExtents=[0.7, 0.5, 0.02], physicsClientId=cid)
        p.createMultiBody(
            0,
            p.createCollisionShape(p.GEOM_BOX, **box),
            p.createVisualShape(p.GEOM_BOX, **box),
            basePosition=[0, 0, -0.02],
            physicsClientId=cid,
        )
        vis = p.createVisualShape(
            p.GEOM_MESH,
            vertices=np.asarray(vertices, np.float64).tolist(),
            indices=np.asarray(faces).ravel().tolist(),
            physicsClientId=cid,
        )
        p.createMultiBody(0, -1, vis, physicsClientId=cid)
        return render(p, cid, cam)


def render_resting(rec: ObjectRecord, cam, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(noisy depth image [H, W] of the object resting on a table at the cell's origin, the placement
    offset: world = object frame + offset)."""
    v = np.asarray(rec.vertices, np.float64)
    offset = np.array([-(v[:, 0].min() + v[:, 0].max()) / 2, -(v[:, 1].min() + v[:, 1].max()) / 2, -v[:, 2].min()])
    return add_noise(depth_on_table(v + offset, rec.faces, cam), cam, rng), offset


def perceived_object(
    rec: ObjectRecord, model, space, perception, cam, spec, world, seed: int, label_samples: int, device
) -> dict[str, Any] | None:
    """One test object seen once: its candidates' true labels ζ [N, 6] and the network's ζ̂ [N, 6], the
    reconstruction's IoU-relevant voxels, and the mean distance of candidate points to the true surface;
    None when perception finds no object (the reason under ``failed``)."""
    rng = np.random.default_rng(seed)
    depth, offset = render_resting(rec, cam, rng)
    cloud = backproject(depth, cam.intrinsics, camera_pose(cam.eye, cam.target))
    try:
        per = perceive_cloud(cloud, perception, spec, world, seed, space, np.asarray(cam.eye, np.float64))
    except PerceptionError as exc:
        return {"failed": str(exc)}
    keep = per.keep if per.keep.any() else per.clear
    idx = np.nonzero(keep)[0]
    if len(idx) == 0:
        return {"failed": "no candidate passes the checks on the reconstruction"}
    pts_true = Grasps.from_array(per.candidates[idx]).moved(per.origin - offset).point  # true object frame
    mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    zeta = true_labels(rec, pts_true, label_samples)
    z_hat = np.zeros((len(idx), len(catalog.TASKS)))
    for t, name in enumerate(catalog.TASKS):
        if (zeta[:, t] >= 0).any():
            score(per, model, name, space, device)
            z_hat[:, t] = per.zeta[idx]
    dist = np.abs(trimesh.proximity.signed_distance(mesh, pts_true[: min(len(pts_true), 500)]))
    return {
        "zeta": zeta,
        "zeta_hat": z_hat,
        "voxels": per.voxels,
        "candidates": len(idx),
        "surface_error_mm": float(1000 * np.mean(dist)),
    }
