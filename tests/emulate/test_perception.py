"""Camera geometry, noise, the table filter and perception determinism."""
import numpy as np

from bakgrasp.emulate.camera import CameraSettings, Intrinsics, add_noise, backproject, camera_pose, render
from bakgrasp.emulate.perception import PerceptionSettings, gripper_boxes, heightfield_mesh, perceive, table_clear
from bakgrasp.sim.gripper import GripperSpec
from bakgrasp.sim.world import world


def test_backprojection_exact_on_a_known_plane():
    intr = Intrinsics()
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
    cam = CameraSettings(target=(-0.4, 0.3, 0.0))  # look beside the object: table only
    depth = render(cell.p, cell.cid, cam)
    pts = backproject(depth, cam.intrinsics, camera_pose(cam.eye, cam.target))
    on_table = (np.abs(pts[:, 0]) < 0.6) & (np.abs(pts[:, 1]) < 0.45) & (pts[:, 2] < 0.01)
    assert on_table.mean() > 0.5
    err = np.abs(pts[on_table, 2])
    # the renderer's depth buffer and pixel-centre convention: about a millimetre at 0.8 m, 45° to the table
    assert np.median(err) < 1.5e-3 and np.percentile(err, 95) < 2e-3


def test_noise_model_is_seeded_and_depth_dependent():
    cam = CameraSettings(grazing=90.0, dropout=0.0, quantization=0.0)
    depth = np.full((60, 80), 1.0)
    depth[:, 40:] = 3.0
    a = add_noise(depth, cam, np.random.default_rng(3))
    b = add_noise(depth, cam, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    s1, s3 = (a[:, :40] - 1.0).std(), (a[:, 40:] - 3.0).std()
    assert abs(s1 - (0.0012 + 0.0019 * 0.36)) < 3e-4 and s3 > 5 * s1
    q = add_noise(depth, CameraSettings(noise_scale=0.0, grazing=90.0, dropout=0.0), np.random.default_rng(0))
    step = 2.85e-3 * 9.0
    np.testing.assert_allclose(np.round(q[:, 40:] / step) * step, q[:, 40:])
    assert (add_noise(np.full((10, 10), 0.3), cam, np.random.default_rng(0)) == 0).all()  # nearer than 0.5 m


def test_table_filter_removes_exactly_the_grasps_below_the_table():
    spec = GripperSpec()
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    z = np.linspace(0.0, 0.08, 33)
    g = np.zeros((len(z), 8))
    g[:, 2], g[:, 5] = z, 1.0  # top-down at height z, palm at p (offset 0): fingertips at z − L
    keep = table_clear(g, np.zeros(len(z)), spec, plane)
    np.testing.assert_array_equal(keep, z - spec.finger_length >= -1e-12)
    # a side grasp: the fingers (open, ±y) reach down by the opening/2 + thickness when rolled vertical
    side = np.array([[0, 0, 0.02, 1.0, 0, 0, np.pi / 2, 0.0], [0, 0, 0.06, 1.0, 0, 0, np.pi / 2, 0.0]])
    n = side[:, 3:6]
    from bakgrasp.sim.grasps import gripper_rotation

    R = gripper_rotation(n, side[:, 6])
    lowest = (side[:, None, 0:3] + np.einsum("nij,mj->nmi", R, gripper_boxes(spec)))[..., 2].min(1)
    np.testing.assert_array_equal(table_clear(side, np.zeros(2), spec, plane), lowest >= 0)
    assert table_clear(side, np.zeros(2), spec, plane).tolist() == [False, True]  # a finger 3.3 cm below p


def test_heightfield_mesh_is_closed_and_covers_the_points():
    rng = np.random.default_rng(0)
    top = np.c_[rng.uniform(-0.05, 0.05, (3000, 2)), np.full(3000, 0.03)]
    mesh, bottom = heightfield_mesh(top, np.array([0, 0, 1.0, 0]), PerceptionSettings())
    assert mesh.is_watertight and mesh.volume > 0
    assert abs(mesh.volume - 0.1 * 0.1 * 0.03) / (0.1 * 0.1 * 0.03) < 0.25
    assert np.allclose(mesh.triangles[bottom][:, :, 2], 0.0)


def test_perception_is_deterministic_and_fast_enough(hammer_cell):
    cell, _, load = hammer_cell
    load()
    cam = CameraSettings()
    spec = GripperSpec()
    st = PerceptionSettings(points=100)
    depth = add_noise(render(cell.p, cell.cid, cam), cam, np.random.default_rng(0))
    a = perceive(depth, cam, st, spec, world(), seed=5)
    b = perceive(depth, cam, st, spec, world(), seed=5)
    np.testing.assert_array_equal(a.candidates, b.candidates)
    np.testing.assert_array_equal(a.keep, b.keep)
    assert len(a.candidates) == 100 * 9 and a.voxels.shape == (50, 50, 50) and a.voxels.sum() > 100
    # the reconstruction sits where the hammer is
    true = cell.obj.world_vertices()
    assert np.abs(a.origin[:2] - (true.min(0)[:2] + true.max(0)[:2]) / 2).max() < 0.01


def test_plane_refit_lands_different_ransac_starts_on_one_plane():
    """Two slightly different RANSAC planes of the same table cloud refit to the identical plane."""
    from bakgrasp.emulate.perception import refine_plane

    rng = np.random.default_rng(3)
    P = np.c_[rng.uniform(-0.3, 0.3, (3000, 2)), rng.normal(0, 0.001, 3000)]
    P = np.concatenate([P, rng.uniform(-0.03, 0.03, (300, 3)) + [0, 0, 0.06]])
    a = refine_plane(P, np.array([0.003, -0.002, 1.0, 0.0005]), 0.004)
    b = refine_plane(P, np.array([-0.002, 0.004, -1.0, 0.001]), 0.004)
    assert np.array_equal(a, b)
    assert a[2] > 0.999 and abs(a[3]) < 5e-4
