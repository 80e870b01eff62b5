"""The gripper-frame occupancy crop of the TOG-CNN (docs/model.md): exact against scipy's trilinear
sampling, in the gripper frame of bakgrasp.grasp, and a network with it trains, saves and loads."""

import numpy as np
import pytest
import torch
from scipy import ndimage

from bakgrasp.config import defaults
from bakgrasp.grasp import Grasps, encode, feature_axes, gripper_rotation
from bakgrasp.model import TOGCNN, crop_offsets, gripper_crop, load_model, save_model


def _grasps(rng, n):
    normal = rng.normal(size=(n, 3))
    normal[: n // 4] = [0.0, 0.0, 1.0]  # the tangent frame's other branch (n = ±z)
    normal[n // 4 : n // 3] = [0.0, 0.0, -1.0]
    return Grasps(
        point=rng.uniform(-0.04, 0.04, (n, 3)),
        normal=normal / np.linalg.norm(normal, axis=1, keepdims=True),
        roll=rng.uniform(0, 2 * np.pi, n),
        standoff=rng.uniform(0, 0.04, n),
    )


def _transform(D, scale):
    T = np.eye(4)
    T[:3, :3] *= scale  # voxels per metre
    T[:3, 3] = D / 2.0
    return T


def test_feature_axes_are_the_gripper_rotation_of_the_encoded_grasp():
    g = _grasps(np.random.default_rng(0), 64)
    f = torch.from_numpy(encode(g, _transform(50, 500.0), 50, 25.0))
    want = gripper_rotation(g.unit_normals(), np.mod(g.roll, np.pi))
    np.testing.assert_allclose(feature_axes(f.double()).numpy(), want, atol=1e-6)
    # a parallel gripper: ψ + π is the same pose, mirrored in x and y (the crop lattice is symmetric in both)
    flipped = gripper_rotation(g.unit_normals(), g.roll + np.pi)
    np.testing.assert_allclose(np.abs(want), np.abs(flipped), atol=1e-9)


@pytest.mark.parametrize("lattice,span", [((2, 12, 6), (4.0, 24.0, 16.0)), ((3, 1, 5), (2.0, 1.0, 9.0))])
def test_gripper_crop_is_scipy_trilinear_with_empty_outside(lattice, span):
    rng = np.random.default_rng(1)
    D = 20
    vox = (rng.random((D, D, D)) < 0.4).astype(np.float32)
    vox[0, :, :] = 1.0  # occupied faces: the crop must not replicate them past the grid
    T = _transform(D, 300.0)
    g = _grasps(rng, 40)
    f = torch.from_numpy(encode(g, T, D, 25.0))
    off = crop_offsets(lattice, span)
    got = gripper_crop(torch.from_numpy(vox)[None, None], f[None], off)[0].numpy()
    R = gripper_rotation(g.unit_normals(), np.mod(g.roll, np.pi))
    u = (g.point @ T[:3, :3].T + T[:3, 3])[:, None, :] + np.einsum("nij,kj->nki", R, off.double().numpy()) - 0.5
    want = ndimage.map_coordinates(vox, u.reshape(-1, 3).T, order=1, mode="grid-constant").reshape(len(g), -1)
    assert (want > 0).any() and (want == 0).any() and ((want > 0) & (want < 1)).any()
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_crop_offsets_lattice():
    off = crop_offsets((2, 3, 1), (4.0, 10.0, 7.0))
    assert off.shape == (6, 3)
    np.testing.assert_allclose(off[:, 0].unique().numpy(), [-2.0, 2.0])
    np.testing.assert_allclose(off[:, 1].unique().numpy(), [-5.0, 0.0, 5.0])
    np.testing.assert_allclose(off[:, 2].unique().numpy(), [0.0])


def _cfg(crop_dim):
    return defaults().model.replace(
        channels=(4, 4, 4, 4), global_dim=8, grasp_dim=8, hidden=16, task_hidden=8, resolution=24, crop_dim=crop_dim
    )


def test_network_with_crop_learns_from_the_crop_and_round_trips(tmp_path):
    torch.manual_seed(0)
    model = TOGCNN(_cfg(8))
    assert model.crop_mlp is not None and "crop_offsets" not in model.state_dict()
    vox = torch.zeros(1, 1, 24, 24, 24)
    vox[..., :12] = 1.0
    g = _grasps(np.random.default_rng(2), 32)
    f = torch.from_numpy(encode(g, _transform(24, 300.0), 24, 25.0))[None]
    xi, z = model(vox, f)
    assert xi.shape == (1, 32, 3) and z.shape == (1, 32, 6)
    xi.sum().backward()
    assert model.crop_mlp[0].weight.grad.abs().sum() > 0  # the crop reaches the loss
    save_model(tmp_path / "m.pt", model, {"grasp": defaults().grasp.to_dict()})
    back, _ = load_model(tmp_path / "m.pt")
    model.eval()
    for a, b in zip(model.score(vox, f[0]), back.score(vox, f[0])):
        torch.testing.assert_close(a, b)


def test_a_model_saved_before_the_crop_loads_as_one_without_it(tmp_path):
    model = TOGCNN(_cfg(0))
    assert model.crop_mlp is None
    cfg = model.cfg.to_dict()
    for key in ("crop_dim", "crop", "crop_span"):
        cfg.pop(key)
    torch.save({"state_dict": model.state_dict(), "config": cfg, "meta": {}}, tmp_path / "old.pt")
    back, _ = load_model(tmp_path / "old.pt")
    assert back.cfg.crop_dim == 0 and back.crop_mlp is None
