"""Camera geometry, noise, the table filter and stop, the height field and perception determinism."""

import numpy as np
import pytest

from bakgrasp.config import defaults
from bakgrasp.grasp import Grasps
from bakgrasp.pinhole import backproject, camera_pose
from bakgrasp.planner.perception import gripper_boxes, heightfield_mesh, perceive, table_clear
from bakgrasp.sim.camera import add_noise, render
from bakgrasp.sim.world import world

MAX_D = defaults().grasp.max_standoff


def test_backprojection_exact_on_a_known_plane():
    intr = defaults().emulate.camera.intrinsics
    # the plane Z = 0.8 + 0.1·X (optical frame): depth per pixel solves z = 0.8 + 0.1·(u − cx)·z/fx
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    depth = 0.8 / (1 - 0.1 * (u - intr.cx) / intr.fx)
    pts = backproject(depth, intr)
    assert len(pts) == intr.width * intr.height
    np.testing.assert_allclose(pts[:, 2], 0.8 + 0.1 * pts[:, 0], atol=1e-12)
    # through a camera pose into the world, and missing pixels are dropped
    depth[0, :10] = 0
    T = camera_pose((0.5, 0.0, 0.6), (0.0, 0.0, 0.0))
    assert len(backproject(depth, intr, T)) == intr.width * intr.height - 10


def test_rendered_table_backprojects_onto_its_plane(hammer_cell):
    cell, _, _ = hammer_cell
    cam = defaults().emulate.camera.replace(target=(-0.4, 0.3, 0.0))  # look beside the object: table only
    depth = render(cell.p, cell.cid, cam)
    pts = backproject(depth, cam.intrinsics, camera_pose(cam.eye, cam.target))
    on_table = (np.abs(pts[:, 0]) < 0.6) & (np.abs(pts[:, 1]) < 0.45) & (pts[:, 2] < 0.01)
    assert on_table.mean() > 0.5
    err = np.abs(pts[on_table, 2])
    # the renderer's depth buffer and pixel-centre convention: about a millimetre at 0.8 m, 45° to the table
    assert np.median(err) < 1.5e-3 and np.percentile(err, 95) < 2e-3


def test_noise_model_is_seeded_and_depth_dependent():
    cam = defaults().emulate.camera.replace(grazing=90.0, dropout=0.0, quantization=0.0)
    depth = np.full((60, 80), 1.0)
    depth[:, 40:] = 3.0
    a = add_noise(depth, cam, np.random.default_rng(3))
    b = add_noise(depth, cam, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    s1, s3 = (a[:, :40] - 1.0).std(), (a[:, 40:] - 3.0).std()
    assert abs(s1 - (0.0012 + 0.0019 * 0.36)) < 3e-4 and s3 > 5 * s1
    q = add_noise(
        depth, defaults().emulate.camera.replace(noise_scale=0.0, grazing=90.0, dropout=0.0), np.random.default_rng(0)
    )
    step = 2.85e-3 * 9.0
    np.testing.assert_allclose(np.round(q[:, 40:] / step) * step, q[:, 40:])
    assert (add_noise(np.full((10, 10), 0.3), cam, np.random.default_rng(0)) == 0).all()  # nearer than 0.5 m


def test_table_filter_removes_exactly_the_grasps_below_the_table():
    spec = defaults().gripper
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    z = np.linspace(0.0, 0.08, 33)
    g = np.zeros((len(z), 8))
    g[:, 2], g[:, 5] = z, 1.0  # top-down at height z, palm at p (offset 0): fingertips at z − L
    keep = table_clear(g, np.zeros(len(z)), spec, plane)
    np.testing.assert_array_equal(keep, z - spec.finger_length >= -1e-12)
    # a side grasp: the fingers (open, ±y) reach down by the opening/2 + thickness when rolled vertical
    side = np.array([[0, 0, 0.02, 1.0, 0, 0, np.pi / 2, 0.0], [0, 0, 0.06, 1.0, 0, 0, np.pi / 2, 0.0]])
    from bakgrasp.grasp import Grasps

    g = Grasps.from_array(side)
    lowest = (g.point[:, None] + np.einsum("nij,mj->nmi", g.rotations(), gripper_boxes(spec)))[..., 2].min(1)
    np.testing.assert_array_equal(table_clear(side, np.zeros(2), spec, plane), lowest >= 0)
    assert table_clear(side, np.zeros(2), spec, plane).tolist() == [False, True]  # a finger 3.3 cm below p


def test_heightfield_mesh_is_closed_and_covers_the_points():
    rng = np.random.default_rng(0)
    top = np.c_[rng.uniform(-0.05, 0.05, (3000, 2)), np.full(3000, 0.03)]
    mesh, bottom = heightfield_mesh(top, np.array([0, 0, 1.0, 0]), defaults().perception)
    assert mesh.is_watertight and mesh.volume > 0
    assert abs(mesh.volume - 0.1 * 0.1 * 0.03) / (0.1 * 0.1 * 0.03) < 0.25
    assert np.allclose(mesh.triangles[bottom][:, :, 2], 0.0)


def test_perception_is_deterministic_and_fast_enough(hammer_cell):
    cell, _, load = hammer_cell
    load()
    cam = defaults().emulate.camera
    spec = defaults().gripper
    st = defaults().perception
    space = defaults().grasp.replace(points=100)
    depth = add_noise(render(cell.p, cell.cid, cam), cam, np.random.default_rng(0))
    a = perceive(depth, cam, st, spec, world(), seed=5, space=space)
    b = perceive(depth, cam, st, spec, world(), seed=5, space=space)
    np.testing.assert_array_equal(a.candidates, b.candidates)
    np.testing.assert_array_equal(a.keep, b.keep)
    assert len(a.candidates) == 100 * 9 and a.voxels.shape == (50, 50, 50) and a.voxels.sum() > 100
    # the reconstruction sits where the hammer is
    true = cell.obj.world_vertices()
    assert np.abs(a.origin[:2] - (true.min(0)[:2] + true.max(0)[:2]) / 2).max() < 0.01


def test_plane_refit_lands_different_ransac_starts_on_one_plane():
    """Two slightly different RANSAC planes of the same table cloud refit to the identical plane."""
    from bakgrasp.planner.perception import refine_plane

    rng = np.random.default_rng(3)
    P = np.c_[rng.uniform(-0.3, 0.3, (3000, 2)), rng.normal(0, 0.001, 3000)]
    P = np.concatenate([P, rng.uniform(-0.03, 0.03, (300, 3)) + [0, 0, 0.06]])
    a = refine_plane(P, np.array([0.003, -0.002, 1.0, 0.0005]), 0.004)
    b = refine_plane(P, np.array([-0.002, 0.004, -1.0, 0.001]), 0.004)
    assert np.array_equal(a, b)
    assert a[2] > 0.999 and abs(a[3]) < 5e-4


def test_a_downward_grasp_on_a_flat_object_stops_above_the_table():
    """A top-down grasp on a 12 mm tall box would put the 40 mm fingers through the table; stopped at the
    table its standoff grows to exactly what clears ``table_margin``, and it still closes on the box.
    Requested standoffs below the stop become one grasp (one execution for BO).  A side grasp is left
    alone."""
    import trimesh

    from bakgrasp.emulate.experiments import PairRunner
    from bakgrasp.planner.perception import Perception, first_occurrence, gripper_clearance, stop_at_table
    from bakgrasp.sim.kinematic import GRASP, close_kinematic

    spec, st = defaults().gripper, defaults().perception
    box = trimesh.creation.box((0.025, 0.08, 0.012))  # centred at the object-frame origin
    origin = np.array([0.0, 0.0, 0.006])  # resting on the table z = 0
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    w = world()
    w.load_object(box.vertices, box.faces)
    try:
        x = np.array(
            [[0, 0, 0.006, 0, 0, 1.0, psi, 0.0] for psi in (0.0, np.pi / 2)]
            + [[0.0125, 0, 0.0, 1.0, 0, 0, 0.0, 0.0]]  # two top-down rolls, one side grasp
            + [[0, 0, 0.006, 0, 0, 1.0, psi, 0.013] for psi in (0.0, np.pi / 2)]
        )  # larger d
        res = close_kinematic(w, spec, x, 0.05)
        x2, res2 = stop_at_table(w, spec, x, res, origin, plane, st, 0.05, MAX_D)
    finally:
        w.clear_object()
    xw = x.copy()
    xw[:, 0:3] += origin
    top = [i for i in (0, 1) if res.outcome[i] == GRASP]
    assert len(top) == 1  # the roll whose fingers span the 25 mm side (the other lands on the box)
    i = top[0]
    assert not table_clear(xw, res.palm_offset, spec, plane, st.table_margin)[i]
    # palm on the box top (z = 12 mm), fingertips 40 mm below it: Δ = 28 mm + the margin
    assert Grasps.from_array(x2).standoff[i] == pytest.approx(spec.finger_length - 0.012 + st.table_margin, abs=1e-4)
    xw2 = x2.copy()
    xw2[:, 0:3] += origin
    h = gripper_clearance(xw2, res2.palm_offset, spec, plane)
    assert h[i] == pytest.approx(st.table_margin, abs=1e-4)
    assert res2.outcome[i] == GRASP and res2.contact_mask[i, :, 1:].any(axis=1).all()
    np.testing.assert_array_equal(x2[2], x[2])  # the side grasp cannot be helped by backing off
    assert res2.palm_offset[2] == res.palm_offset[2]
    # both requested standoffs stop at one height: one grasp, exactly; perception keeps its first copy
    np.testing.assert_array_equal(x2[i + 3], x2[i])
    assert res2.palm_offset[i + 3] == res2.palm_offset[i]
    first = first_occurrence(x2)
    assert first[:3].all() and not first[i + 3]
    # a BO request at either standoff (palm pose from the approach) is one execution, at the stopped d
    runner = PairRunner(
        None,
        Perception(origin, box, plane, None, None, x2, res2.palm_offset, first, res2.outcome, first),
        "handover",
        spec,
        w,
        MAX_D,
        st,
    )
    k0, d0 = runner.executed(x[i])
    k1, d1 = runner.executed(x[i + 3])
    assert k0 == k1 and d0 == d1 == pytest.approx(Grasps.from_array(x2).standoff[i])
    assert runner.executed(x[2])[0] != k0
    off = st.replace(table_stop=False)
    x3, _ = stop_at_table(w, spec, x, res, origin, plane, off, 0.05, MAX_D)
    np.testing.assert_array_equal(x3, x)


def test_height_field_keeps_a_cup_open_where_the_camera_looked_in():
    """A cup seen obliquely: its inner far wall is visible, the bottom is not.  Filled blindly, the opening
    gets a lid at rim height; capped by the camera's lines of sight it stays at least 2 cm deep."""
    eye = np.array([0.55, 0.0, 0.60])
    a = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    rim = np.concatenate([np.c_[r * np.cos(a), r * np.sin(a), np.full_like(a, 0.09)] for r in (0.031, 0.034, 0.037)])
    far = a[np.cos(a) < -0.3]  # the inner wall facing the camera
    inner = np.concatenate(
        [np.c_[0.03 * np.cos(far), 0.03 * np.sin(far), np.full_like(far, z)] for z in np.linspace(0.03, 0.088, 20)]
    )
    near = a[np.cos(a) > 0.0]  # the outside the camera sees
    outer = np.concatenate(
        [
            np.c_[0.038 * np.cos(near), 0.038 * np.sin(near), np.full_like(near, z)]
            for z in np.linspace(0.005, 0.088, 25)
        ]
    )
    pts = np.concatenate([rim, inner, outer])
    plane, st = np.array([0.0, 0.0, 1.0, 0.0]), defaults().perception

    def depth_at_centre(mesh):
        locs, _, _ = mesh.ray.intersects_location([[0.0, 0.0, 1.0]], [[0.0, 0.0, -1.0]])
        return 0.09 - locs[:, 2].max()

    lidded, _ = heightfield_mesh(pts, plane, st)
    open_, _ = heightfield_mesh(pts, plane, st, eye)
    assert depth_at_centre(lidded) < 0.005
    assert depth_at_centre(open_) > 0.02
    assert open_.is_watertight and open_.volume < lidded.volume
