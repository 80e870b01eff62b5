"""TOG-CNN shapes, ranges, encode-once = per-pair network, learning on a fixed batch, weights-only loading."""

import pytest
import torch

from bakgrasp.config import defaults
from bakgrasp.errors import BadData
from bakgrasp.model import TOGCNN, load_model, model_space, save_model

SMALL = defaults().model.replace(channels=(4, 8, 8, 8), global_dim=16, grasp_dim=16, hidden=32, task_hidden=16)


def _batch(B=2, G=32, seed=0):
    g = torch.Generator().manual_seed(seed)
    vox = (torch.rand(B, 1, 50, 50, 50, generator=g) > 0.7).float()
    grasps = torch.rand(B, G, 8, generator=g) * 2 - 1
    return vox, grasps


def test_output_shapes_and_ranges():
    torch.manual_seed(0)
    m = TOGCNN(SMALL)
    vox, grasps = _batch()
    xi, z = m(vox, grasps)
    assert xi.shape == (2, 32, 3) and z.shape == (2, 32, 6)
    assert (xi >= 0).all() and (xi <= 1).all()
    xi2, z2 = m(vox, grasps, tasks=torch.tensor([1, 4]))
    assert z2.shape == (2, 32, 2)
    m.eval()
    s_xi, s_z = m.score(vox[:1], grasps[0], chunk=10)  # chunked scoring of one object
    assert s_xi.shape == (32, 3) and s_z.shape == (32, 6) and ((s_z >= 0) & (s_z <= 1)).all()


def test_encode_once_scores_equal_the_network_run_per_grasp_task_pair():
    torch.manual_seed(1)
    m = TOGCNN(SMALL).eval()
    vox, grasps = _batch(B=1, G=12, seed=2)
    xi, zeta = m.score(vox, grasps[0], precision="fp32")
    xi16, zeta16 = m.score(vox, grasps[0], precision="bf16")  # bf16: the same scores to bf16's precision
    torch.testing.assert_close(xi16, xi, atol=2e-2, rtol=2e-2)
    torch.testing.assert_close(zeta16, zeta, atol=2e-2, rtol=2e-2)
    with torch.no_grad():
        for gi in range(12):
            for t in range(6):
                xi1, z1 = m(vox, grasps[:, gi : gi + 1], tasks=torch.tensor([t]))
                torch.testing.assert_close(xi1[0, 0], xi[gi], atol=1e-5, rtol=1e-5)
                torch.testing.assert_close(torch.sigmoid(z1[0, 0, 0]), zeta[gi, t], atol=1e-5, rtol=1e-5)


def test_a_few_adam_steps_reduce_the_loss_on_a_fixed_batch():
    from bakgrasp.learn.train import losses

    torch.manual_seed(0)
    m = TOGCNN(SMALL)
    vox, grasps = _batch(G=64)
    g = torch.Generator().manual_seed(3)
    # targets that depend on the grasp, as the real labels do (part = where p is; ξ = smooth in p)
    zeta = (grasps[..., :1] > 0).float().expand(2, 64, 6).clone()
    batch = dict(
        voxels=vox, grasps=grasps, xi=(grasps[..., :3] + 1) / 2, zeta=zeta, mask=torch.rand(2, 64, 6, generator=g) > 0.3
    )
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    st = defaults().train
    m.eval()  # no dropout noise in the comparison
    with torch.no_grad():
        first = float(losses(m, batch, st)["loss"])
    m.train()
    for _ in range(40):
        opt.zero_grad()
        losses(m, batch, st)["loss"].backward()
        opt.step()
    m.eval()
    with torch.no_grad():
        assert float(losses(m, batch, st)["loss"]) < 0.7 * first


def test_saved_model_loads_with_weights_only(tmp_path):
    torch.manual_seed(0)
    m = TOGCNN(SMALL)
    grasp = defaults().grasp.to_dict()
    save_model(tmp_path / "model.pt", m, {"grasp": grasp})
    m2, meta = load_model(tmp_path / "model.pt")
    assert meta == {"grasp": grasp} and m2.cfg == SMALL and not m2.training
    assert model_space(meta) == defaults().grasp
    with pytest.raises(BadData, match="no grasp space"):
        model_space({"d_scale": 25.0}, tmp_path / "model.pt")
    for (k, a), (_, b) in zip(m.state_dict().items(), m2.state_dict().items()):
        assert torch.equal(a, b), k
