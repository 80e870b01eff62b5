"""The plain per-run BoTorch loop: the reference the batched engine is measured and checked against.

One run at a time, at the engine's settings: ``SingleTaskGP`` (the engine's kernel, likelihood and φ input
transform, warm-started from the run's previous fit as the engine's members are) → ``fit_gpytorch_mll``
(L-BFGS-B to convergence) → ``LogExpectedImprovement`` / ``UpperConfidenceBound`` → ``optimize_acqf``
(``gen_candidates_scipy``'s L-BFGS-B) from the engine's starts: ``raw_samples`` points from the member's own
generator, the best ``restarts`` of them by the acquisition → evaluate → append.  The member generators are
the engine's, so the initial design, the raw points and BAK's kernel draws are the ones the engine uses.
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
    """One run of ``member.method`` (random, se, phi, sum, bak) with the plain BoTorch loop (box domains)."""
    s, d, T = settings, domain.dim, settings.trials
    t0 = time.perf_counter()
    g_init, g_acq, g_bak = member_generators(member)
    U = torch.zeros(1, T, d, dtype=torch.float64)
    Y = torch.zeros(1, T, dtype=torch.float64)
    used = np.full((1, T), "init", dtype=object)
    for t in range(s.n_init):
        U[0, t] = domain.sample(1, g_init)[0]
        Y[0, t] = objective(U[:, t])[0]
    state = None
    for t in range(s.n_init, T):
        if member.method == "random":
            x = domain.sample(1, g_acq)
            used[0, t] = "random"
        else:
            k = bak_draw(g_bak, s.p) if member.method == "bak" else member.method
            used[0, t] = k
            x, state = _step(U[0, :t], standardize(Y[:, :t])[0], transform, k, state, domain, g_acq, s)
        U[0, t] = x.reshape(-1)
        Y[0, t] = objective(U[:, t])[0]
    secs = time.perf_counter() - t0
    return BOResult([member], U, Y, used, {}, secs, secs / max(T - s.n_init, 1))


def _step(U, Ys, transform, kernel: str, state, domain, g_acq, s: BOSettings) -> tuple[torch.Tensor, dict]:
    """One trial of one run: fit, then the acquisition's optimum from the engine's starts."""
    w = torch.tensor(method_weights(kernel), dtype=torch.float64)
    model = build_model(U, Ys, transform, w, state, s.lengthscale, s.phi_lengthscale)
    model.train()
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    model.eval()
    state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    if s.acquisition == "ucb":
        acq = UpperConfidenceBound(model, beta=s.ucb_beta)
    else:
        acq = LogExpectedImprovement(model, best_f=Ys.max())
    raw = domain.sample(s.acq_opt.raw_samples, g_acq)
    with torch.no_grad():
        top = acq(raw.unsqueeze(1)).topk(min(s.acq_opt.restarts, len(raw))).indices
    bounds = torch.stack([torch.zeros(domain.dim), torch.ones(domain.dim)]).to(torch.float64)
    x, _ = optimize_acqf(acq, bounds=bounds, q=1, num_restarts=len(top), batch_initial_conditions=raw[top].unsqueeze(1))
    return x, state
