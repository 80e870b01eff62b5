"""The converged GP fit, per member and fast: each member's marginal likelihood maximised by its own
L-BFGS-B to convergence, the members batched, the converged ones dropping out.

The engine's batched ``SingleTaskGP`` (:func:`~.engine.build_model`) holds G members' hyperparameters.
BoTorch's ``fit_gpytorch_mll`` already fits such a model member by member (batched L-BFGS-B,
``fmin_l_bfgs_b_batched``), but every evaluation runs GPyTorch's whole model on all G members — the
converged ones included — and recomputes the φ input transform of the training inputs each time.  The
number of evaluations is set by the slowest member, so most of that work is wasted.

Here the loss is the same function of the same raw parameters — ``−ExactMarginalLogLikelihood`` per
member: −(log N(y; c, K + σ²I) + Σ log priors) / n, with K = w_SE·k_SE + w_φ·k_φ on the transformed
inputs (computed once) and the constraints' own transforms — evaluated on the *active members only*,
as a few batched dense tensor operations.  The optimiser, its options, bounds and stopping rules are
BoTorch's (``fmin_l_bfgs_b_batched``, driven by :mod:`.lbfgsb`), so the optimum is the one
``fit_gpytorch_mll`` finds for each member alone (``tests/bo/test_fused.py``).  A member's idle
sub-kernel (weight 0 this trial) keeps its hyperparameters, as in the engine's other fits.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from botorch.models import SingleTaskGP
from botorch.optim.utils import get_parameters_and_bounds
from botorch.optim.utils.numpy_utils import get_per_element_bounds

from .kernels import SwitchKernel
from .lbfgsb import minimize_batched


def idle_masks(model: SingleTaskGP) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """(parameter, per-member 0/1) for the sub-kernels of a batched :class:`SwitchKernel`: 0 where the
    member's weight on that kernel is 0.  Without the mask the hyperpriors alone would pull an idle
    kernel's hyperparameters towards their prior mode while BAK uses the other one."""
    k = model.covar_module
    if not isinstance(k, SwitchKernel) or k.weights.dim() < 2:
        return []
    out = []
    for sub, col in ((k.k_se, 0), (k.k_phi, 1)):
        keep = (k.weights[..., col] != 0).double()
        out += [(p, keep) for p in sub.parameters() if p.requires_grad and p.dim() >= 1 and p.shape[0] == len(keep)]
    return out


def _members(t: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    return t.index_select(0, idx)


def sq_dist(a: torch.Tensor, b: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
    """Squared distances [A, r, s] between a [A, r, m] and b [A, s, m] as ‖a‖² + ‖b‖² − 2ab (a batched
    matrix product, not an [A, r, s, m] difference tensor), both shifted by ``centre`` [A, 1, m] first (the
    training points' mean, as GPyTorch's ``sq_dist`` does, so that the cancellation stays small)."""
    a, b = a - centre, b - centre
    d2 = a.pow(2).sum(-1, keepdim=True) + b.pow(2).sum(-1).unsqueeze(-2) - 2 * a @ b.transpose(-1, -2)
    return d2.clamp_min(0.0)


class GaussianNLL(torch.autograd.Function):
    """½(rᵀK⁻¹r + log|K|) per member of K [A, n, n] (symmetric positive definite) and r [A, n, 1], with the
    closed-form gradients ∂/∂K = ½(K⁻¹ − ααᵀ), ∂/∂r = α (α = K⁻¹r) from one Cholesky factor.  Autograd
    through ``cholesky`` and ``cholesky_solve`` gets the same numbers with several more n³ triangular
    solves; at the fit's sizes that backward costs five times the forward (#33)."""

    @staticmethod
    def forward(ctx, K: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        L = torch.linalg.cholesky(K)
        a = torch.cholesky_solve(r, L)
        ctx.save_for_backward(L, a)
        logdet = 2.0 * torch.log(torch.diagonal(L, dim1=-2, dim2=-1)).sum(-1)
        return 0.5 * ((r * a).sum((-1, -2)) + logdet)

    @staticmethod
    def backward(ctx, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        L, a = ctx.saved_tensors
        g = g[:, None, None]
        dK = 0.5 * g * (torch.cholesky_inverse(L) - a @ a.transpose(-1, -2))
        return dK, g * a


class FusedMLL:
    """−MLL per member of a batched engine GP as a function of its raw parameters (module docstring)."""

    def __init__(self, model: SingleTaskGP):
        k = model.covar_module
        self.model = model
        self.names = [
            "likelihood.noise_covar.raw_noise",
            "mean_module.raw_constant",
            "covar_module.k_se.raw_outputscale",
            "covar_module.k_se.base_kernel.raw_lengthscale",
            "covar_module.k_phi.raw_outputscale",
            "covar_module.k_phi.base_kernel.raw_lengthscale",
        ]
        params = dict(model.named_parameters())
        self.params = {n: params[n] for n in self.names}
        self.noise = model.likelihood.noise_covar
        self.parts = [(k.k_se, slice(0, k.d)), (k.k_phi, slice(k.d, k.d + k.m))]
        with torch.no_grad():
            X = model.train_inputs[0]
            # BoTorch keeps the training inputs transformed in eval mode, as given in train mode
            tf = getattr(model, "input_transform", None)
            self.Z = tf(X) if tf is not None and model.training else X
        self.y = model.train_targets  # [G, n]
        self.w = k.weights  # [G, 2]
        self.n = self.y.shape[-1]

    def loss(self, idx: torch.Tensor, raw: dict[str, torch.Tensor]) -> torch.Tensor:
        """[A] losses of members ``idx`` at raw parameters ``raw`` (each [A, ...])."""
        Z, y, w = _members(self.Z, idx), _members(self.y, idx), _members(self.w, idx)
        noise = self.noise.raw_noise_constraint.transform(raw[self.names[0]])  # [A, 1]
        K = torch.diag_embed(noise.expand(-1, self.n))
        prior = self.noise.noise_prior.log_prob(noise).flatten(1).sum(-1)
        for j, (kern, dims) in enumerate(self.parts):
            os = kern.raw_outputscale_constraint.transform(raw[self.names[2 + 2 * j]])  # [A]
            base = kern.base_kernel
            ls = base.raw_lengthscale_constraint.transform(raw[self.names[3 + 2 * j]])  # [A, 1, m]
            z = Z[..., dims] / ls
            d2 = sq_dist(z, z, z.mean(-2, keepdim=True))
            K = K + (w[:, j] * os)[:, None, None] * torch.exp(-0.5 * d2)
            prior = prior + kern.outputscale_prior.log_prob(os) + base.lengthscale_prior.log_prob(ls).flatten(1).sum(-1)
        r = (y - raw[self.names[1]].unsqueeze(-1)).unsqueeze(-1)
        nll = GaussianNLL.apply(K, r) + 0.5 * self.n * math.log(2 * math.pi)
        return (nll - prior) / self.n


def fit_converged(model: SingleTaskGP, options: dict | None = None) -> np.ndarray:
    """Each member's hyperparameters to its own L-BFGS-B optimum of :class:`FusedMLL` (in place); returns the
    number of iterations per member.  Idle sub-kernels are put back as they were."""
    f = FusedMLL(model)
    G = f.y.shape[0]
    _, bounds = get_parameters_and_bounds(model)
    bounds = {n.removeprefix("model."): b for n, b in bounds.items()}
    shapes = {n: p.shape[1:] for n, p in f.params.items()}
    sizes = [max(int(np.prod(s)), 1) for s in shapes.values()]
    x0 = np.concatenate([p.detach().reshape(G, -1).numpy() for p in f.params.values()], axis=1)
    idle = [(p, keep, p.detach().clone()) for p, keep in idle_masks(model)]

    def unpack(x: torch.Tensor) -> dict[str, torch.Tensor]:
        parts = torch.split(x, sizes, dim=1)
        return {n: v.reshape(len(x), *s) for (n, s), v in zip(shapes.items(), parts)}

    def f_and_grad(x: np.ndarray, batch_indices: list[int]) -> tuple[np.ndarray, np.ndarray]:
        idx = torch.as_tensor(batch_indices, dtype=torch.long)
        xt = torch.from_numpy(np.ascontiguousarray(x)).requires_grad_(True)
        value = f.loss(idx, unpack(xt))
        (grad,) = torch.autograd.grad(value.sum(), xt)
        return value.detach().numpy(), grad.numpy()

    xs, nit = minimize_batched(
        f_and_grad, x0, bounds=get_per_element_bounds(f.params, bounds, torch.Size([G])), **(options or {})
    )
    with torch.no_grad():
        for n, v in unpack(torch.as_tensor(np.asarray(xs))).items():
            f.params[n].copy_(v.to(f.params[n]))
        for p, keep, old in idle:
            k = keep.reshape(-1, *[1] * (p.dim() - 1)).to(p)
            p.copy_(k * p + (1 - k) * old)
    model.eval()
    return nit


class FusedPosterior:
    """The fitted batched GP's posterior of the latent f at points of a subset of members, as dense tensor
    operations on each member's cached Cholesky factor of K + σ²I (equal to ``model.posterior`` to
    rounding, ``tests/bo/test_fused.py``): what the converged acquisition evaluates for the members whose
    L-BFGS-B problems have not converged."""

    def __init__(self, model: SingleTaskGP):
        k = model.covar_module
        with torch.no_grad():
            f = FusedMLL(model)
            self.Z, self.w, self.transform = f.Z, f.w, getattr(model, "input_transform", None)
            self.parts = [
                (dims, kern.outputscale.detach().reshape(-1), kern.base_kernel.lengthscale.detach())
                for kern, dims in ((k.k_se, slice(0, k.d)), (k.k_phi, slice(k.d, k.d + k.m)))
            ]
            self.c = model.mean_module.constant.detach().reshape(-1)
            self.centre = [self.Z[..., dims].mean(-2, keepdim=True) for dims, _, _ in self.parts]  # [G, 1, m]
            K = self.cov(torch.arange(len(self.w)), self.Z, self.Z)
            K = K + torch.diag_embed(model.likelihood.noise.detach().reshape(-1, 1).expand(-1, self.Z.shape[1]))
            self.L = torch.linalg.cholesky(K)
            self.alpha = torch.cholesky_solve((f.y - self.c.unsqueeze(-1)).unsqueeze(-1), self.L)  # [G, n, 1]

    def cov(self, idx: torch.Tensor, z1: torch.Tensor, z2: torch.Tensor) -> torch.Tensor:
        """[A, r, s] prior covariance of members ``idx`` between transformed points z1 [A, r, ·], z2 [A, s, ·]."""
        w = _members(self.w, idx)
        out = 0.0
        for j, (dims, os, ls) in enumerate(self.parts):
            a, b = z1[..., dims] / _members(ls, idx), z2[..., dims] / _members(ls, idx)
            d2 = sq_dist(a, b, _members(self.centre[j], idx) / _members(ls, idx))
            out = out + (w[:, j] * _members(os, idx))[:, None, None] * torch.exp(-0.5 * d2)
        return out

    def __call__(self, idx: torch.Tensor, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, variance) [A, R] of members ``idx`` at unit-cube points X [A, R, d]."""
        z = self.transform(X) if self.transform is not None else X
        Zi = _members(self.Z, idx)
        Ks = self.cov(idx, Zi, z)  # [A, n, R]
        mean = _members(self.c, idx).unsqueeze(-1) + (Ks * _members(self.alpha, idx)).sum(-2)
        v = torch.linalg.solve_triangular(_members(self.L, idx), Ks, upper=False)
        w = _members(self.w, idx)
        prior_var = sum(w[:, j : j + 1] * _members(os, idx).unsqueeze(-1) for j, (_, os, _) in enumerate(self.parts))
        return mean, prior_var - v.pow(2).sum(-2)


def refine_converged(objective, starts: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """Each (member, start) of ``starts`` [G, R, d] climbed to a local maximum of ``objective(idx, X [A, R,
    d]) → [A, R]`` over its free coordinates in [0, 1], each its own L-BFGS-B problem (BoTorch's
    ``fmin_l_bfgs_b_batched``, as ``gen_candidates_scipy``); an evaluation computes only the members with a
    problem not yet converged (a value depends on its own point only, so the converged problems' points,
    computed alongside, change nothing)."""
    G, R, d = starts.shape
    x0 = starts.detach().reshape(G * R, d)
    cols = torch.nonzero(free).flatten()
    current = x0.clone()

    def f_and_grad(x: np.ndarray, batch_indices: list[int]) -> tuple[np.ndarray, np.ndarray]:
        pi = torch.as_tensor(batch_indices, dtype=torch.long)
        current[pi.unsqueeze(-1), cols] = torch.from_numpy(np.ascontiguousarray(x)).to(current)
        members = torch.unique(pi // R)
        X = current.reshape(G, R, d)[members].clone().requires_grad_(True)
        value = objective(members, X)  # [A, R]
        (grad,) = torch.autograd.grad(-value.sum(), X)
        pos = torch.searchsorted(members, pi // R) * R + pi % R  # each problem's row in the sub-batch
        return (-value.detach().reshape(-1)[pos]).numpy(), grad.reshape(-1, d)[pos][:, cols].numpy()

    xs, _ = minimize_batched(
        f_and_grad,
        x0[:, cols].numpy().copy(),
        bounds=[(0.0, 1.0)] * len(cols),
        maxiter=2000,  # gen_candidates_scipy's (optimize_acqf's) limit
    )
    out = x0.clone()
    out[:, cols] = torch.as_tensor(np.asarray(xs), dtype=out.dtype).reshape(G * R, len(cols))
    return out.reshape(G, R, d)
