"""The trainer's fast paths compute what the plain ones did: trilinear features = grid_sample, the vertical
rotation = the per-cell formula, the split trunk = the full one, the task subset = all tasks' loss."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from bakgrasp.config import defaults
from bakgrasp.learn import dataset as D
from bakgrasp.learn.train import forward, losses
from bakgrasp.model import TOGCNN, MaskDropout, gripper_crop, sample_trilinear, use_bf16

SMALL = dict(channels=(4, 8, 8, 8), global_dim=16, grasp_dim=16, hidden=32, task_hidden=16)


@pytest.mark.parametrize("S", [25, 13, 7])
def test_trilinear_features_equal_grid_sample_with_their_gradients(S):
    torch.manual_seed(S)
    m = torch.randn(2, 5, S, S, S, requires_grad=True)
    u = torch.rand(2, 300, 3) * 2.4 - 1.2  # beyond [-1, 1] too: the border is clamped
    ours = sample_trilinear(m, u)
    ref = (
        F.grid_sample(
            m, u[..., [2, 1, 0]].reshape(2, 300, 1, 1, 3), mode="bilinear", padding_mode="border", align_corners=False
        )
        .reshape(2, 5, 300)
        .transpose(1, 2)
    )
    torch.testing.assert_close(ours, ref, atol=1e-6, rtol=1e-6)
    (g1,) = torch.autograd.grad((ours**2).sum(), m)
    (g2,) = torch.autograd.grad((ref**2).sum(), m)
    torch.testing.assert_close(g1, g2, atol=1e-5, rtol=1e-5)
    with torch.no_grad():
        torch.testing.assert_close(sample_trilinear(m, u), ref.detach(), atol=1e-6, rtol=1e-6)


def _per_cell(vox, R):
    """The general per-cell rotation (the reference the slice gather must equal)."""
    n = vox.shape[0]
    idx = np.indices(vox.shape).reshape(3, -1).T + 0.5 - n / 2
    src = np.floor(idx @ R + n / 2).astype(np.int64)
    ok = ((src >= 0) & (src < n)).all(axis=1)
    out = np.zeros(n**3, dtype=vox.dtype)
    out[ok] = vox[src[ok, 0], src[ok, 1], src[ok, 2]]
    return out.reshape(vox.shape)


def test_vertical_rotation_by_slices_equals_the_per_cell_formula():
    vox = (np.random.default_rng(0).random((50, 50, 50)) > 0.6).astype(np.uint8)
    for k in range(60):
        R = D.random_rotation("vertical", np.random.default_rng([0, k]))
        assert np.array_equal(D.rotate_voxels(vox, R), _per_cell(vox, R)), k
    R = D.random_rotation("so3", np.random.default_rng(1))
    assert np.array_equal(D.rotate_voxels(vox, R), _per_cell(vox, R))


def test_mask_dropout_keeps_half_scales_by_two_and_follows_the_seed():
    d = MaskDropout(0.5)
    x = torch.ones(200_000)
    torch.manual_seed(3)
    a = d(x)
    torch.manual_seed(3)
    assert torch.equal(a, d(x))
    assert set(a.unique().tolist()) == {0.0, 2.0} and abs(float((a > 0).float().mean()) - 0.5) < 0.01
    assert torch.equal(d.eval()(x), x)


def test_split_trunk_equals_the_full_trunk_on_the_concatenated_input():
    torch.manual_seed(0)
    net = TOGCNN(defaults().model.replace(**SMALL)).eval()
    vox = (torch.rand(2, 1, 50, 50, 50) > 0.7).float()
    g = torch.rand(2, 64, 8) * 2 - 1
    with torch.no_grad():
        enc = net.encode(vox)
        local = [sample_trilinear(m, g[..., 0:3]) for m in enc["maps"]]
        crop = [net.crop_mlp(gripper_crop(enc["voxels"], g, net.crop_offsets))] if net.crop_mlp is not None else []
        full = net.trunk(torch.cat([enc["g"][:, None].expand(2, 64, -1), *local, *crop, net.grasp_mlp(g)], dim=-1))
        torch.testing.assert_close(net.grasp_code(enc, g), full, atol=1e-5, rtol=1e-5)


def test_the_task_subset_gives_the_all_task_loss():
    torch.manual_seed(0)
    net = TOGCNN(defaults().model.replace(**SMALL)).eval()
    st = defaults().train
    mask = torch.zeros(2, 32, 6, dtype=torch.bool)
    mask[0, :, [0, 3]] = True
    mask[1, :, 0] = True
    batch = {
        "voxels": (torch.rand(2, 1, 50, 50, 50) > 0.7).float(),
        "grasps": torch.rand(2, 32, 8) * 2 - 1,
        "xi": torch.rand(2, 32, 3),
        "zeta": (torch.rand(2, 32, 6) > 0.5).float(),
        "mask": mask,
    }
    _, z, _, m, _ = forward(net, batch)
    assert z.shape[-1] == 2 and m.shape[-1] == 2
    with torch.no_grad():
        xi_hat, z_all = net(batch["voxels"], batch["grasps"])
        bce = F.binary_cross_entropy_with_logits(z_all[mask], batch["zeta"][mask])
        torch.testing.assert_close(losses(net, batch, st)["zeta_bce"], bce)


def test_precision_policy():
    cpu = torch.device("cpu")
    assert not use_bf16(cpu, "fp32") and use_bf16(cpu, "bf16") and use_bf16(torch.device("cuda"), "auto")
    assert use_bf16(cpu, "auto") == bool(torch.cpu._is_avx512_bf16_supported())
