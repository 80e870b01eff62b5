"""Rotations move voxels and grasps together; samples are deterministic."""

import numpy as np
from scipy import ndimage

from bakgrasp.grasp import encode as grasp_features
from bakgrasp.grasp import gripper_rotation
from bakgrasp.learn.dataset import GraspDataset, Shards, random_rotation, rotate_voxels


def _occupied(vox, feats, grow: int = 0):
    idx = np.floor((feats[:, :3] + 1.0) * vox.shape[0] / 2).astype(int).clip(0, vox.shape[0] - 1)
    occ = ndimage.binary_dilation(vox > 0, np.ones((3, 3, 3)), iterations=grow) if grow else vox > 0
    return occ[idx[:, 0], idx[:, 1], idx[:, 2]]


def test_rotated_grasp_points_land_on_occupied_voxels_of_the_rotated_grid(dataset):
    s = Shards(dataset / "data" / "shards")
    rng = np.random.default_rng(0)
    for i in range(len(s.objects)):
        vox = np.asarray(s.voxels[i])
        T = np.asarray(s.objects[i]["transform"])
        x = np.asarray(s.x[s.rows(i)])
        base = _occupied(vox, grasp_features(x, T, 50, 25.0))
        assert base.mean() >= 0.99
        quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # exact on the lattice
        np.testing.assert_array_equal(
            _occupied(rotate_voxels(vox, quarter), grasp_features(x, T, 50, 25.0, quarter)), base
        )
        for kind in ("vertical", "so3"):
            R = random_rotation(kind, rng)
            f = grasp_features(x, T, 50, 25.0, R)
            inside = (np.abs(f[:, :3]) < 1.0).all(axis=1)  # parts rotated past the grid's faces are cropped
            assert inside.mean() >= 0.8
            rv = rotate_voxels(vox, R)
            # nearest-neighbour resampling moves a surface by up to one cell: every point is on or next to an
            # occupied cell, most are on one
            assert _occupied(rv, f, grow=1)[inside].all()
            assert _occupied(rv, f)[inside].mean() >= 0.8
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.allclose(random_rotation("vertical", rng)[2], [0, 0, 1])


def test_rotation_keeps_the_physical_gripper_pose():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    psi = rng.uniform(0, np.pi, 200)
    x = np.concatenate([np.zeros((200, 3)), n, psi[:, None], np.full((200, 1), 0.02)], axis=1)
    R = random_rotation("so3", rng)
    f = grasp_features(x, np.eye(4), 50, 25.0, R)
    np.testing.assert_allclose(f[:, 3:6], n @ R.T, atol=1e-6)
    y_before = gripper_rotation(n, psi)[:, :, 1] @ R.T
    y_after = gripper_rotation(f[:, 3:6].astype(float), f[:, 6].astype(float) * np.pi)[:, :, 1]
    np.testing.assert_allclose(np.abs((y_before * y_after).sum(1)), 1.0, atol=1e-5)  # same closing axis (±)
    np.testing.assert_allclose(f[:, 7], 0.5)


def test_items_are_objects_by_grasps_and_deterministic(dataset):
    s = Shards(dataset / "data" / "shards")
    ds = GraspDataset(s, s.split("train"), 64, "vertical", seed=5, repeats=2)
    assert len(ds) == 6
    a, b = ds[1], ds[1]
    assert a["voxels"].shape == (1, 50, 50, 50) and a["grasps"].shape == (64, 8)
    assert a["xi"].shape == (64, 3) and a["zeta"].shape == (64, 6) and a["mask"].dtype.is_floating_point is False
    for k in a:
        assert (a[k] == b[k]).all()
    ds.set_epoch(1)
    assert not (ds[1]["grasps"] == a["grasps"]).all()
    assert (a["zeta"][~a["mask"]] == 0).all()
