"""The kinematic fast path against the physics-stepping reference on a sample of procedural objects.

Issue acceptance: the same outcome code on ≥ 95 % of grasps and contact points within 2 mm.  "Within
2 mm" is measured per physics contact point (grasps both paths call a grasp): its distance to the fast
path's pad rectangle for that finger (pad face at the fast path's joint position, over the pad's x–z
extent) — the physics engine reports a contact manifold on the pad, the fast path a patch on it.
"""

import numpy as np
import pytest

from bakgrasp.config import defaults
from bakgrasp.grasp import Grasps, grid, sample_surface
from bakgrasp.objects.ingest import procedural_record
from bakgrasp.sim.gripper import pad_y
from bakgrasp.sim.kinematic import GRASP, close_kinematic
from bakgrasp.sim.physics import close_physics
from bakgrasp.sim.world import SimWorld

CATEGORIES = ("mug", "knife", "screwdriver", "pan", "fork", "hammer", "pen")


def _pad_distance(spec, grasps, res, i, f, pts):
    pose = Grasps.from_array(grasps[i]).poses(res.palm_offset[i : i + 1])[0]
    R, palm = pose[:3, :3], pose[:3, 3]
    loc = (pts - palm) @ R
    dx = np.maximum(np.abs(loc[:, 0]) - spec.finger_width / 2, 0.0)
    dz = np.maximum(np.maximum(-loc[:, 2], loc[:, 2] - spec.finger_length), 0.0)
    dy = loc[:, 1] - pad_y(spec, f, res.q[i, f])
    return np.sqrt(dx**2 + dy**2 + dz**2)


@pytest.mark.slow
def test_fast_path_agrees_with_the_physics_reference():
    spec, world = defaults().gripper, SimWorld()
    same, total, dist, grasps_both = 0, 0, [], 0
    try:
        for k, cat in enumerate(CATEGORIES):
            rec = procedural_record(cat, 0)
            pts, nrm, _ = sample_surface(rec.mesh, 8, seed=11 + k)
            g = grid(defaults().grasp, pts, nrm).array()  # 8 points × 3 rolls × 3 standoffs
            radius = float(np.linalg.norm(rec.vertices, axis=1).max())
            world.load_object(rec.vertices, rec.faces)
            kin = close_kinematic(world, spec, g, radius)
            ph = close_physics(world, spec, g, radius)
            world.clear_object()
            same += int((kin.outcome == ph.outcome).sum())
            total += len(g)
            for i in np.nonzero((kin.outcome == GRASP) & (ph.outcome == GRASP))[0]:
                grasps_both += 1
                for f in (0, 1):
                    dist.extend(_pad_distance(spec, g, kin, i, f, ph.contact_points[i, f][ph.contact_mask[i, f]]))
    finally:
        world.close()
    dist = np.asarray(dist)
    assert total == len(CATEGORIES) * 72
    assert same / total >= 0.95, f"outcome agreement {same / total:.3f}"
    assert grasps_both >= 40 and len(dist) >= 2 * grasps_both
    assert (dist <= 2e-3).mean() >= 0.95, f"contacts within 2 mm: {(dist <= 2e-3).mean():.3f}"
    assert np.median(dist) <= 5e-4
