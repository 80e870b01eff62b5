"""Kernels of the paper (Sec. 3.1) on GPyTorch, and the input map that appends φ(x) to x.

The GP sees z = [u, φ̃(x)] where u ∈ [0,1]^d is x scaled to the unit cube and φ̃ = φ scaled to [0,1]^m
by its spread over the domain (:class:`PhiAugment`, a BoTorch input transform).  On z:

* ``se``  — k_SE(x, x′) = σ²·exp(−½ (u − u′)ᵀ diag(ℓ)⁻² (u − u′))           (eq. 1, ARD over the d dims)
* ``phi`` — k_φ(x, x′) = k_SE(φ(x), φ(x′))                                   (SE on the m φ dims)
* ``sum`` — k_sum = k_SE + k_φ
* ``bak`` — Bernoulli Alternation Kernel (eq. 2): at every trial θ ~ U(0, 1) from the run's own
  generator; k_SE if θ ≤ p, else k_φ, for that trial's posterior and acquisition.

All four are one :class:`SwitchKernel`: ``w_se·k_SE + w_φ·k_φ`` with per-batch-member weights
w ∈ {0, 1}² (se (1,0), phi (0,1), sum (1,1), bak redrawn per trial).  That lets every run of every
method of a benchmark share one batched GP: each member keeps its own hyperparameters, and a component
with weight 0 gets no gradient, so a BAK run's k_φ keeps the values of the last trial that used it.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import torch
from botorch.models.transforms.input import InputTransform
from botorch.models.utils.gpytorch_modules import get_covar_module_with_dim_scaled_prior
from gpytorch.constraints import GreaterThan, Interval
from gpytorch.kernels import Kernel, RBFKernel, ScaleKernel
from gpytorch.priors import GammaPrior, LogNormalPrior

from ..schema import BO_METHODS as METHODS  # noqa: F401 — the names config may use
from ..schema import GP_METHODS  # noqa: F401 — the names config may use

WEIGHTS = {"se": (1.0, 0.0), "phi": (0.0, 1.0), "sum": (1.0, 1.0)}


class _FixedBatchShape:
    """GPyTorch recomputes a composite kernel's batch shape from all sub-kernels on every access (a walk
    over its modules: ~40 % of a small batched fit). Ours are built with one shape throughout."""

    @property
    def batch_shape(self) -> torch.Size:
        return self._batch_shape

    @batch_shape.setter
    def batch_shape(self, val: torch.Size) -> None:
        self._batch_shape = val


class _ScaleKernel(_FixedBatchShape, ScaleKernel):
    pass


def _scaled(dims: list[int], batch_shape: torch.Size, lengthscale: float | Sequence[float] = 0.0) -> ScaleKernel:
    """σ²·RBF with ARD over ``dims``.  Lengthscale prior: BoTorch's dimension-scaled LogNormal (Hvarfner
    et al. 2024; median e^√2·√d ≈ 4.1·√d in unit-cube units) when ``lengthscale`` is 0, else LogNormal with
    median ``lengthscale`` (one for all dims, or one per dim) and log-σ 0.5 (a problem-informed scale; it
    starts at the median)."""
    ls = torch.as_tensor(lengthscale, dtype=torch.get_default_dtype()).flatten()
    if ls.numel() not in (1, len(dims)):
        raise ValueError(f"lengthscale: {ls.numel()} values for {len(dims)} dims (give one, or one per dim)")
    if bool((ls < 0).any()) or (ls.numel() > 1 and bool((ls == 0).any())):
        raise ValueError(f"lengthscale: {ls.tolist()} must be > 0 (or one 0: BoTorch's default prior)")
    if bool((ls > 0).all()):
        floor = min(2.5e-2, 0.5 * float(ls.min()))
        prior = (
            LogNormalPrior(loc=float(ls.log()), scale=0.5)
            if ls.numel() == 1
            else LogNormalPrior(loc=ls.log(), scale=torch.full_like(ls, 0.5))
        )
        base = RBFKernel(
            ard_num_dims=len(dims),
            batch_shape=batch_shape,
            lengthscale_prior=prior,
            lengthscale_constraint=GreaterThan(floor, transform=None),
            active_dims=dims,
        )
        base.lengthscale = ls.expand(*batch_shape, 1, len(dims))
    else:
        base = get_covar_module_with_dim_scaled_prior(ard_num_dims=len(dims), batch_shape=batch_shape, active_dims=dims)
    return _ScaleKernel(
        base,
        batch_shape=batch_shape,
        outputscale_prior=GammaPrior(2.0, 2.0),
        outputscale_constraint=Interval(1e-3, 20.0, initial_value=1.0),
    )


class SwitchKernel(_FixedBatchShape, Kernel):
    """k(z, z′) = w_se·k_SE(u, u′) + w_φ·k_SE(φ̃, φ̃′); weights are a buffer [*batch, 2], set per trial."""

    def __init__(
        self,
        d: int,
        m: int,
        batch_shape: torch.Size = torch.Size(),  # noqa: B008 — immutable
        weights: torch.Tensor | None = None,
        lengthscale: float | Sequence[float] | None = None,
        phi_lengthscale: float | None = None,
    ):
        """``lengthscale``: prior median(s) of k_SE (one, or one per u dim; None: BoTorch's prior);
        ``phi_lengthscale``: that of k_φ (None: ``lengthscale`` when it is one number, else BoTorch's)."""
        super().__init__(batch_shape=batch_shape)
        self.d, self.m = d, m
        lengthscale = 0.0 if lengthscale is None else lengthscale  # _scaled's 0: BoTorch's prior
        self.k_se = _scaled(list(range(d)), batch_shape, lengthscale)
        if phi_lengthscale is None:
            phi_lengthscale = lengthscale if np.ndim(lengthscale) == 0 else 0.0
        self.k_phi = _scaled(list(range(d, d + m)), batch_shape, phi_lengthscale)
        w = torch.ones(*batch_shape, 2) if weights is None else weights
        self.register_buffer("weights", w.to(torch.get_default_dtype()).expand(*batch_shape, 2).clone())

    def set_weights(self, weights: torch.Tensor) -> None:
        self.weights = weights.to(self.weights).reshape(self.weights.shape)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False, **params):
        w = self.weights.to(x1)
        shape = (*w.shape[:-1], 1) if diag else (*w.shape[:-1], 1, 1)
        w_se, w_phi = w[..., 0].reshape(shape), w[..., 1].reshape(shape)
        out = 0.0
        if bool((w[..., 0] != 0).any()):
            out = out + w_se * self.k_se(x1, x2, diag=diag).to_dense()
        if bool((w[..., 1] != 0).any()):
            out = out + w_phi * self.k_phi(x1, x2, diag=diag).to_dense()
        return out


def method_weights(method: str) -> tuple[float, float]:
    if method in WEIGHTS:
        return WEIGHTS[method]
    raise KeyError(f"method {method!r} has fixed weights only for {', '.join(WEIGHTS)} (bak draws per trial)")


def bak_draw(rng: np.random.Generator, p: float = 0.5) -> str:
    """Eq. 2: θ ~ U(0,1); k_SE if θ ≤ p else k_φ."""
    return "se" if rng.uniform() <= p else "phi"


class PhiAugment(InputTransform, torch.nn.Module):
    """BoTorch input transform u ∈ [0,1]^d → z = [u, (φ(x(u)) − lo)/(hi − lo)], x(u) = lower + u·(upper − lower)."""

    def __init__(
        self,
        phi: Callable[[torch.Tensor], torch.Tensor],
        bounds: torch.Tensor,
        phi_lo: torch.Tensor,
        phi_hi: torch.Tensor,
    ):
        super().__init__()
        self.transform_on_train = True
        self.transform_on_eval = True
        self.transform_on_fantasize = True
        self.phi = phi
        self.register_buffer("bounds", bounds.clone())
        self.register_buffer("phi_lo", phi_lo.clone())
        self.register_buffer("phi_span", (phi_hi - phi_lo).clamp_min(1e-12).clone())

    def to_domain(self, u: torch.Tensor) -> torch.Tensor:
        return self.bounds[0] + u * (self.bounds[1] - self.bounds[0])

    def transform(self, X: torch.Tensor) -> torch.Tensor:
        p = (self.phi(self.to_domain(X)) - self.phi_lo) / self.phi_span
        return torch.cat([X, p], dim=-1)
