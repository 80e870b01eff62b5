import math

import pytest
import torch
from botorch.test_functions import Ackley, Rastrigin

from bakgrasp.bo.functions import NAMES, get, make_phi


def paper_ackley(x, a=20.0, b=0.2, c=2 * math.pi):
    d = x.shape[-1]
    return -a * torch.exp(-b * torch.sqrt((x**2).sum(-1) / d)) - torch.exp(torch.cos(c * x).sum(-1) / d) + a + math.e


def paper_rastrigin(x, a=10.0, c=2.0):
    return (x**2).sum(-1) - (a * torch.cos(c * math.pi * x)).sum(-1) + a * x.shape[-1]


@pytest.mark.parametrize(
    "name,dim,half", [("ackley2d", 2, 10), ("ackley2d_far", 2, 100), ("ackley10d", 10, 10), ("rastrigin10d", 10, 5)]
)
def test_values_equal_botorch_and_the_paper(name, dim, half):
    b = get(name)
    assert b.dim == dim and b.lower == -half and b.upper == half and b.optimum == 0.0
    x = (torch.rand(64, dim, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 2 - 1) * half
    box = [(-half, half)] * dim
    ref = (Ackley(dim=dim, bounds=box) if name.startswith("ackley") else Rastrigin(dim=dim, bounds=box)).evaluate_true(
        x
    )
    paper = paper_ackley(x) if name.startswith("ackley") else paper_rastrigin(x)
    torch.testing.assert_close(b(x), ref)
    torch.testing.assert_close(b(x), paper)
    assert float(b(torch.zeros(1, dim))) == pytest.approx(0.0, abs=1e-12)
    assert b(x).shape == (64,) and b(x.reshape(8, 8, dim)).shape == (8, 8)


def test_phi_is_the_papers():
    x = torch.tensor([[1.0, -2.0], [0.5, 0.25]], dtype=torch.float64)
    a = get("ackley2d").phi(x)
    torch.testing.assert_close(a[:, 0], -0.2 * torch.sqrt((x**2).mean(-1)))
    torch.testing.assert_close(a[:, 1], torch.cos(2 * math.pi * x).mean(-1))
    r = get("rastrigin10d").phi(torch.ones(1, 10, dtype=torch.float64))
    torch.testing.assert_close(r, torch.tensor([[10.0, 100.0]], dtype=torch.float64))


def test_phi_variants_are_deterministic_and_different():
    b = get("ackley2d")
    x = torch.rand(32, 2, dtype=torch.float64) * 20 - 10
    exact = make_phi(b, "exact")(x)
    for v in ("noisy", "biased", "misleading"):
        f1, f2 = make_phi(b, v, seed=3), make_phi(b, v, seed=3)
        torch.testing.assert_close(f1(x), f2(x))
        assert not torch.allclose(f1(x), exact)
    # biased φ is the exact one about a shifted centre: its optimum moved away from 0
    biased = make_phi(b, "biased", shift=0.3, seed=0)
    assert float(biased(torch.zeros(1, 2))[0, 0]) < float(exact.new_tensor(0.0)) - 1e-3
    with pytest.raises(KeyError, match="wiggly"):
        make_phi(b, "wiggly")


def test_unknown_benchmark():
    with pytest.raises(KeyError, match="known"):
        get("sphere3d")
    assert set(NAMES) == {"ackley2d", "ackley2d_far", "ackley10d", "rastrigin10d", "branin_fid50", "branin_fid0"}


def test_the_low_fidelity_branins_phi_is_botorchs_multi_fidelity_branin():
    """f is Branin (= AugmentedBranin at fidelity 1); φ the multi-fidelity Branin at s = 0.5 / 0, which is
    not f (the benchmark where φ informs but does not determine f)."""
    from botorch.test_functions import Branin
    from botorch.test_functions.multi_fidelity import AugmentedBranin

    u = torch.rand(64, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    for name, s in (("branin_fid50", 0.5), ("branin_fid0", 0.0)):
        b = get(name)
        x = b.bounds[0] + u * (b.bounds[1] - b.bounds[0])
        assert b.bounds.tolist() == [[-5.0, 0.0], [10.0, 15.0]] and b.optimum == pytest.approx(0.397887)
        aug = AugmentedBranin()
        torch.testing.assert_close(b(x), aug.evaluate_true(torch.cat([x, torch.ones(64, 1)], -1)))
        torch.testing.assert_close(b(x), Branin().evaluate_true(x))
        phi = b.phi(x)
        assert phi.shape == (64, 1)
        torch.testing.assert_close(phi[:, 0], aug.evaluate_true(torch.cat([x, torch.full((64, 1), s)], -1)))
        assert float((b.cost_from_phi(phi) - b(x)).abs().max()) > 1.0  # φ is not f
