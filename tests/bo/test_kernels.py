import numpy as np
import torch
from gpytorch.kernels import RBFKernel, ScaleKernel

from bakgrasp.bo.functions import get, phi_spread
from bakgrasp.bo.kernels import PhiAugment, SwitchKernel, bak_draw


def _setup():
    b = get("ackley2d")
    lo, hi = phi_spread(b)
    tr = PhiAugment(b.phi, b.bounds, lo, hi)
    g = torch.Generator().manual_seed(0)
    u1, u2 = torch.rand(7, 2, generator=g), torch.rand(5, 2, generator=g)
    return b, tr, u1, u2


def _rbf(ls, scale):
    k = ScaleKernel(RBFKernel(ard_num_dims=ls.numel()))
    k.base_kernel.lengthscale = ls
    k.outputscale = scale
    return k


def test_k_phi_is_se_on_phi_and_sum_is_the_sum():
    b, tr, u1, u2 = _setup()
    z1, z2 = tr.transform(u1), tr.transform(u2)
    k = SwitchKernel(2, 2)
    k.k_se.base_kernel.lengthscale = torch.tensor([[0.3, 0.7]])
    k.k_se.outputscale = torch.tensor(1.3)
    k.k_phi.base_kernel.lengthscale = torch.tensor([[0.2, 0.4]])
    k.k_phi.outputscale = torch.tensor(0.8)
    se = _rbf(torch.tensor([[0.3, 0.7]]), 1.3)(u1, u2).to_dense()
    phi_n1 = (b.phi(tr.to_domain(u1)) - tr.phi_lo) / tr.phi_span
    phi_n2 = (b.phi(tr.to_domain(u2)) - tr.phi_lo) / tr.phi_span
    kphi = _rbf(torch.tensor([[0.2, 0.4]]), 0.8)(phi_n1, phi_n2).to_dense()
    for w, want in (((1.0, 0.0), se), ((0.0, 1.0), kphi), ((1.0, 1.0), se + kphi)):
        k.set_weights(torch.tensor(w))
        torch.testing.assert_close(k(z1, z2).to_dense(), want)
        torch.testing.assert_close(k(z1, z1, diag=True), torch.diagonal(k(z1, z1).to_dense()))


def test_batched_weights_select_per_member():
    _, tr, u1, _ = _setup()
    z = tr.transform(u1).expand(3, -1, -1)
    k = SwitchKernel(2, 2, torch.Size([3]), torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    K = k(z, z).to_dense()
    torch.testing.assert_close(K[2], K[0] + K[1])
    assert not torch.allclose(K[0], K[1])


def test_bak_draw_frequency_and_reproducibility():
    for p in (0.5, 0.2):
        draws = [bak_draw(np.random.default_rng(7), p) for _ in range(1)]
        rng = np.random.default_rng(123)
        seq = [bak_draw(rng, p) for _ in range(4000)]
        share = seq.count("se") / len(seq)
        assert abs(share - p) < 0.03, (p, share)
        rng2 = np.random.default_rng(123)
        assert seq == [bak_draw(rng2, p) for _ in range(4000)]
        assert draws[0] in ("se", "phi")


def test_lengthscale_prior_median_is_configurable():
    """Default: BoTorch's dimension-scaled prior (median e^√2·√d); a problem scale: LogNormal at that median."""
    default = SwitchKernel(8, 3)
    prior = default.k_se.base_kernel.lengthscale_prior
    assert np.isclose(float(prior.loc), np.sqrt(2) + 0.5 * np.log(8))
    k = SwitchKernel(8, 3, lengthscale=0.2)
    for part in (k.k_se, k.k_phi):
        base = part.base_kernel
        assert np.isclose(float(torch.exp(base.lengthscale_prior.loc)), 0.2)
        assert torch.allclose(base.lengthscale, torch.full_like(base.lengthscale, 0.2))


def test_per_dim_lengthscale_priors_and_a_separate_phi_scale():
    """One median per u dim for k_SE (prior and start), k_φ its own; a wrong count or a zero is refused."""
    import pytest

    k = SwitchKernel(3, 2, lengthscale=(0.1, 0.2, 0.4), phi_lengthscale=0.3)
    se, phi = k.k_se.base_kernel, k.k_phi.base_kernel
    torch.testing.assert_close(torch.exp(se.lengthscale_prior.loc), torch.tensor([0.1, 0.2, 0.4]))
    torch.testing.assert_close(se.lengthscale.flatten(), torch.tensor([0.1, 0.2, 0.4]))
    assert torch.allclose(phi.lengthscale, torch.full_like(phi.lengthscale, 0.3))
    # per-dim k_SE without a φ scale: k_φ keeps BoTorch's default prior
    default = SwitchKernel(3, 2, lengthscale=(0.1, 0.2, 0.4)).k_phi.base_kernel.lengthscale_prior
    assert np.isclose(float(default.loc), np.sqrt(2) + 0.5 * np.log(2))
    with pytest.raises(ValueError, match="2 values for 3 dims"):
        SwitchKernel(3, 2, lengthscale=(0.1, 0.2))
    with pytest.raises(ValueError, match="must be > 0"):
        SwitchKernel(3, 2, lengthscale=(0.1, 0.0, 0.2))
