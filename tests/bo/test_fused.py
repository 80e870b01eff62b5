"""The converged engine (bakgrasp.bo.fused): the same losses, optima and posteriors as GPyTorch/BoTorch,
per member, whatever else shares the batch."""

import json

import numpy as np
import pytest
import torch
from botorch.acquisition import LogExpectedImprovement
from botorch.fit import fit_gpytorch_mll
from botorch.optim import optimize_acqf
from gpytorch.mlls import ExactMarginalLogLikelihood

from bakgrasp.bo.domains import BoxDomain
from bakgrasp.bo.engine import BatchedBO, BOSettings, Member, acquisition_value, build_model, standardize
from bakgrasp.bo.functions import get, phi_spread
from bakgrasp.bo.fused import FusedMLL, FusedPosterior, GaussianNLL, fit_converged, refine_converged
from bakgrasp.bo.kernels import PhiAugment
from bakgrasp.bo.prior import RankPrior
from bakgrasp.config import defaults

W = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0]])  # se, phi, sum, sum
ACTIVE = {0: ("k_se",), 1: ("k_phi",), 2: ("k_se", "k_phi"), 3: ("k_se", "k_phi")}


FREE = torch.ones(2, dtype=torch.bool)


def _acq(post: FusedPosterior, best: torch.Tensor, settings: BOSettings):
    return lambda i, X: acquisition_value(*post(i, X), best[i], settings)


def _problem(n: int = 12, G: int = 4, seed: int = 0):
    b = get("ackley2d")
    lo, hi = phi_spread(b)
    tr = PhiAugment(b.phi, b.bounds, lo, hi)
    U = torch.rand(G, n, 2, generator=torch.Generator().manual_seed(seed))
    return tr, U, standardize(-b(tr.to_domain(U)))


def _loss(model) -> torch.Tensor:
    model.train()
    out = -ExactMarginalLogLikelihood(model.likelihood, model)(model(*model.train_inputs), model.train_targets)
    model.eval()
    return out.detach()


def _values(model, g: int | None, kernels: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """The constrained hyperparameters of member g (None: a single-member model) that its loss depends on."""
    k = model.covar_module

    def pick(t: torch.Tensor) -> torch.Tensor:
        return t.detach().reshape(1 if g is None else len(W), -1)[0 if g is None else g]

    out = {"noise": pick(model.likelihood.noise), "mean": pick(model.mean_module.constant)}
    for name in kernels:
        sub = getattr(k, name)
        out[name + ".os"] = pick(sub.outputscale)
        out[name + ".ls"] = pick(sub.base_kernel.lengthscale)
    return out


def test_the_closed_form_nll_gradient_is_autograds_through_cholesky():
    g = torch.Generator().manual_seed(3)
    X = torch.randn(3, 9, 11, generator=g, dtype=torch.float64)
    K = (X @ X.transpose(-1, -2) / 9 + 0.2 * torch.eye(9, dtype=torch.float64)).requires_grad_(True)
    r = torch.randn(3, 9, 1, generator=g, dtype=torch.float64, requires_grad=True)
    L = torch.linalg.cholesky(K)
    ref = 0.5 * ((r * torch.cholesky_solve(r, L)).sum((-1, -2)) + 2 * L.diagonal(dim1=-2, dim2=-1).log().sum(-1))
    weights = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)  # distinct upstream gradients per member
    want = torch.autograd.grad((ref * weights).sum(), (K, r))
    got_v = GaussianNLL.apply(K, r)
    got = torch.autograd.grad((got_v * weights).sum(), (K, r))
    torch.testing.assert_close(got_v, ref.detach())
    for a, b in zip(got, want):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-11)
    sym = lambda K, r: GaussianNLL.apply(0.5 * (K + K.transpose(-1, -2)), r)  # noqa: E731
    assert torch.autograd.gradcheck(sym, (K.detach().requires_grad_(True), r.detach().requires_grad_(True)))


def test_the_fused_loss_is_gpytorchs_per_member():
    tr, U, Y = _problem()
    model = build_model(U, Y, tr, W)
    model.train()
    f = FusedMLL(model)
    raw = {n: p.detach() for n, p in f.params.items()}
    np.testing.assert_allclose(f.loss(torch.arange(4), raw).numpy(), _loss(model).numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        f.loss(torch.tensor([2]), {n: v[[2]] for n, v in raw.items()}).numpy(), _loss(model)[[2]]
    )


TIGHT = {"pgtol": 1e-9, "factr": 10.0}  # and for scipy.optimize.minimize (fit_gpytorch_mll alone), by its names:
SCIPY_TIGHT = {"gtol": 1e-9, "ftol": 10.0 * np.finfo(float).eps}


@pytest.mark.parametrize("options", [None, TIGHT], ids=["default", "tight"])
def test_the_converged_fit_reaches_fit_gpytorch_mlls_optimum_per_member(options):
    """Each member of the batch fitted together = that member's own model fitted by ``fit_gpytorch_mll``.
    With L-BFGS-B's default stopping rule (factr 1e7, pgtol 1e-5) a flat valley stops the two at slightly
    different points — BoTorch's own batched fit differs from the per-member one as much (2e-4 of the loss
    here) — so the losses agree to 1e-3; stopped tightly, to 1e-7, and so do the hyperparameters the loss
    depends on (an idle kernel's stay as they were: the engine's rule; alone, its prior pulls them)."""
    tr, U, Y = _problem()
    batched = build_model(U, Y, tr, W)
    fit_converged(batched, options)
    got = _loss(batched)
    for g in range(len(W)):
        alone = build_model(U[g], Y[g], tr, W[g])
        alone.train()
        fit_gpytorch_mll(
            ExactMarginalLogLikelihood(alone.likelihood, alone),
            optimizer_kwargs={"options": SCIPY_TIGHT if options else {}},
        )
        alone.eval()
        if len(ACTIVE[g]) == 2:
            assert float(got[g]) == pytest.approx(float(_loss(alone)), rel=1e-3 if options is None else 1e-7)
        if options is not None:
            a, b = _values(batched, g, ACTIVE[g]), _values(alone, None, ACTIVE[g])
            for key in a:
                np.testing.assert_allclose(a[key].numpy(), b[key].numpy(), rtol=1e-3, atol=1e-5, err_msg=f"{g} {key}")


def test_early_exit_changes_no_fit_and_no_acquisition_optimum():
    """Members that converge drop out of the evaluations: the batch's result equals each member's alone."""
    tr, U, Y = _problem()
    batched = build_model(U, Y, tr, W)
    fit_converged(batched)
    settings = BOSettings.of(defaults().bo, engine="converged")
    post = FusedPosterior(batched)
    best = Y.max(-1).values
    starts = torch.rand(4, 3, 2, generator=torch.Generator().manual_seed(5))
    whole = refine_converged(_acq(post, best, settings), starts, FREE)
    for g in range(len(W)):
        alone = build_model(U[g : g + 1], Y[g : g + 1], tr, W[g : g + 1])
        fit_converged(alone)
        for (n, p), (_, q) in zip(alone.named_parameters(), batched.named_parameters()):
            assert torch.equal(p[0], q[g]), n
        one = refine_converged(_acq(FusedPosterior(alone), best[g : g + 1], settings), starts[g : g + 1], FREE)
        assert torch.equal(one[0], whole[g])


def test_the_fused_posterior_is_the_models():
    tr, U, Y = _problem()
    model = build_model(U, Y, tr, W)
    fit_converged(model)
    X = torch.rand(4, 7, 2, generator=torch.Generator().manual_seed(2))
    post = model.posterior(X)
    mean, var = FusedPosterior(model)(torch.arange(4), X)
    np.testing.assert_allclose(mean.numpy(), post.mean.squeeze(-1).detach().numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(var.numpy(), post.variance.squeeze(-1).detach().numpy(), rtol=0, atol=1e-9)


def test_the_converged_acquisition_reaches_optimize_acqfs_optimum():
    """From the same starts, each member's refined optimum equals ``optimize_acqf``'s on its own model (same
    hyperparameters, log-EI, L-BFGS-B with gen_candidates_scipy's limits)."""
    tr, U, Y = _problem()
    batched = build_model(U, Y, tr, W)
    fit_converged(batched)
    settings = BOSettings.of(defaults().bo)
    post, best = FusedPosterior(batched), Y.max(-1).values
    starts = torch.rand(4, 3, 2, generator=torch.Generator().manual_seed(7))
    ours = refine_converged(_acq(post, best, settings), starts, FREE)
    with torch.no_grad():
        a = acquisition_value(*post(torch.arange(4), ours), best, settings)
    pick = ours[torch.arange(4), a.argmax(-1)]
    for g in range(len(W)):
        alone = build_model(U[g], Y[g], tr, W[g])
        alone.load_state_dict(
            {n: v[g] for n, v in batched.state_dict().items() if v.dim() and v.shape[0] == len(W)}, strict=False
        )
        alone.eval()
        x, val = optimize_acqf(
            LogExpectedImprovement(alone, best_f=best[g]),
            bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]),
            q=1,
            num_restarts=3,
            batch_initial_conditions=starts[g].unsqueeze(1),
        )
        assert float(a[g].max()) == pytest.approx(float(val), abs=1e-6)
        np.testing.assert_allclose(pick[g].numpy(), x.reshape(-1).numpy(), atol=1e-3)


def test_a_converged_run_resumed_from_its_json_state_is_identical():
    tr, U, _ = _problem()
    b = get("ackley2d")

    def obj(u):
        return -b(tr.to_domain(u))

    bo = defaults().bo
    s = BOSettings.of(
        bo,
        trials=6,
        n_init=2,
        engine="converged",
        acq_opt={**bo.acq_opt.to_dict(), "raw_samples": 32, "restarts": 2},
    )
    ms = [Member("bak", 0, 1), Member("sum", 1, 1), Member("pibo", 2, 1)]
    prior = RankPrior(
        lambda u: -(u - 0.3).pow(2).sum(-1), torch.rand(64, 2, generator=torch.Generator().manual_seed(1)), 5.0
    )
    whole = BatchedBO(obj, BoxDomain(2), tr, ms, s, prior=prior).run()
    e = BatchedBO(obj, BoxDomain(2), tr, ms, s, prior=prior)
    for _ in range(4):
        x, _ = e.ask()
        e.tell(x, obj(x))
    resumed = BatchedBO(obj, BoxDomain(2), tr, ms, s, prior=prior)
    resumed.load_state_dict(json.loads(json.dumps(e.state_dict())))
    r = resumed.run()
    assert torch.equal(r.U, whole.U) and torch.equal(r.Y, whole.Y)
