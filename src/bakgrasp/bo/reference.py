"""The plain per-run BoTorch loop: the reference the batched engine is measured and checked against.

One run at a time: ``SingleTaskGP`` (same kernel, likelihood and φ input transform as the engine) →
``fit_gpytorch_mll`` (L-BFGS-B to convergence) → ``LogExpectedImprovement`` / ``UpperConfidenceBound``
→ ``optimize_acqf`` → evaluate → append.  Same member generators as the engine, so the initial design
and BAK's kernel draws are identical.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import torch
from botorch.acquisition import LogExpectedImprovement, UpperConfidenceBound
from botorch.fit import fit_gpytorch_mll
from botorch.optim import optimize_acqf
from gpytorch.mlls import ExactMarginalLogLikelihood

from .engine import BOResult, BOSettings, Member, build_model, member_generators, standardize
from .kernels import PhiAugment, bak_draw, method_weights


def reference_run(
    objective: Callable[[torch.Tensor], torch.Tensor],
    domain,
    transform: PhiAugment,
    member: Member,
    settings: BOSettings,
) -> BOResult:
    """One run of ``member.method`` with the plain BoTorch loop (box domains)."""
    s, d, T = settings, domain.dim, settings.trials
    t0 = time.perf_counter()
    g_init, g_acq, g_bak = member_generators(member)
    U = torch.zeros(1, T, d, dtype=torch.float64)
    Y = torch.zeros(1, T, dtype=torch.float64)
    used = np.full((1, T), "init", dtype=object)
    for t in range(s.n_init):
        U[0, t] = domain.sample(1, g_init)[0]
        Y[0, t] = objective(U[:, t])[0]
    bounds = torch.stack([torch.zeros(d), torch.ones(d)]).to(torch.float64)
    for t in range(s.n_init, T):
        if member.method == "random":
            x = domain.sample(1, g_acq)
            used[0, t] = "random"
        else:
            k = bak_draw(g_bak, s.p) if member.method == "bak" else member.method
            used[0, t] = k
            Ys = standardize(Y[:, :t])[0]
            model = build_model(U[0, :t], Ys, transform, torch.tensor(method_weights(k), dtype=torch.float64))
            fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
            if s.acquisition == "ucb":
                acq = UpperConfidenceBound(model, beta=s.ucb_beta)
            else:
                acq = LogExpectedImprovement(model, best_f=Ys.max())
            torch.manual_seed(int(torch.randint(2**31 - 1, (1,), generator=g_acq)))  # optimize_acqf's own draws
            x, _ = optimize_acqf(
                acq, bounds=bounds, q=1, num_restarts=s.acq_opt.restarts, raw_samples=s.acq_opt.raw_samples
            )
        U[0, t] = x.reshape(-1)
        Y[0, t] = objective(U[:, t])[0]
    secs = time.perf_counter() - t0
    return BOResult([member], U, Y, used, {}, secs, secs / max(T - s.n_init, 1))
