"""Batched BO-BAK (Algorithm 1): every run × method of one problem advances together as one tensor program.

Per trial n, for all members at once (a member = one run of one method):

1. kernel choice: se/phi/sum fixed; bak draws θ ~ U(0,1) from the member's own generator (eq. 2);
2. one ``SingleTaskGP`` with batch shape [G] over the members' data (y standardised per member) and a
   :class:`~bakgrasp.bo.kernels.SwitchKernel`; hyperparameters refit by maximising the marginal
   likelihood (Adam, warm-started from the previous trial: independent losses summed, so each member's
   update equals the one it would get alone);
3. acquisition (log-EI by default, UCB selectable) from the batched posterior, maximised per member:
   ``raw_samples`` random points → the best ``restarts`` refined by Adam on the free coordinates →
   projected onto the domain;
4. evaluate the objective on all members' points, append.

Random-search members draw uniformly.  Every random choice of a member comes from generators seeded by
(seed, run) for the initial design (shared by all methods of a run: common random numbers) and by
(seed, run, method) for the rest, so a member's trajectory does not depend on which others share its batch.

Numerical robustness: a Cholesky/NotPSD failure while fitting is retried with 100× more jitter; if that
fails too the last good hyperparameters are kept; a failure in the acquisition falls back to a random
point. Each fallback is counted in :attr:`BOResult.fallbacks`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import gpytorch
import numpy as np
import torch
from botorch.acquisition.analytic import _log_ei_helper
from botorch.models import SingleTaskGP
from botorch.models.utils.gpytorch_modules import get_gaussian_likelihood_with_lognormal_prior
from gpytorch.mlls import ExactMarginalLogLikelihood
from linear_operator.utils.errors import NotPSDError

from ..schema import BOSettings
from .kernels import GP_METHODS, METHODS, PhiAugment, SwitchKernel, bak_draw, method_weights

METHOD_CODE = {m: i for i, m in enumerate(METHODS)}


@dataclass(frozen=True)
class Member:
    method: str
    run: int
    seed: int

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r} (known: {', '.join(METHODS)})")


@dataclass
class BOResult:
    members: list[Member]
    U: torch.Tensor  # [B, T, d] unit-cube inputs
    Y: torch.Tensor  # [B, T] objective values (maximised)
    kernel_used: np.ndarray  # [B, T] "init" | "random" | "se" | "phi" | "sum"
    fallbacks: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    seconds_per_trial: float = 0.0

    def best_so_far(self) -> torch.Tensor:
        return torch.cummax(self.Y, dim=1).values


def member_generators(m: Member) -> tuple[torch.Generator, torch.Generator, np.random.Generator]:
    """(initial design, acquisition starts, BAK draws) generators of a member."""
    init = torch.Generator().manual_seed(int(np.random.SeedSequence([m.seed, m.run, 0]).generate_state(1)[0]))
    acq = torch.Generator().manual_seed(
        int(np.random.SeedSequence([m.seed, m.run, 1, METHOD_CODE[m.method]]).generate_state(1)[0]))
    bak = np.random.default_rng(np.random.SeedSequence([m.seed, m.run, 2]))
    return init, acq, bak


def standardize(Y: torch.Tensor) -> torch.Tensor:
    """Per member (row): (y − mean)/std, std := 1 when fewer than two points or constant."""
    mean = Y.mean(-1, keepdim=True)
    std = Y.std(-1, keepdim=True) if Y.shape[-1] > 1 else torch.ones_like(mean)
    std = torch.where(std > 1e-9, std, torch.ones_like(std))
    return (Y - mean) / std


def build_model(U: torch.Tensor, Ys: torch.Tensor, transform: PhiAugment, weights: torch.Tensor,
                state: dict | None = None, lengthscale: float | tuple[float, ...] = 0.0,
                phi_lengthscale: float | None = None) -> SingleTaskGP:
    """A batched SingleTaskGP on u [G, n, d] → standardised y [G, n]; warm-started from ``state``."""
    G = U.shape[0]
    bs = torch.Size([G]) if U.ndim == 3 else torch.Size()
    kernel = SwitchKernel(U.shape[-1], transform.phi_lo.numel(), bs, lengthscale=lengthscale,
                          phi_lengthscale=phi_lengthscale)
    model = SingleTaskGP(U, Ys.unsqueeze(-1), likelihood=get_gaussian_likelihood_with_lognormal_prior(bs),
                         covar_module=kernel, input_transform=transform, outcome_transform=None)
    model = model.to(U)
    if state is not None:
        model.load_state_dict(state, strict=False)
    kernel.set_weights(weights)
    return model


def fit_adam(model: SingleTaskGP, steps: int, lr: float) -> None:
    """Maximise the (batched) marginal likelihood plus priors with Adam; losses of members are summed."""
    model.train()
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=lr)
    X = model.train_inputs[0]
    # BoTorch's priors use untransformed constraints (bounds on the raw value, meant for L-BFGS-B):
    # with Adam we project back onto them after every step.
    boxed = [(p, c) for _, p, c in model.named_parameters_and_constraints()
             if c is not None and not c.enforced and p.requires_grad]
    for _ in range(steps):
        opt.zero_grad()
        loss = -mll(model(X), model.train_targets).sum()
        loss.backward()
        opt.step()
        with torch.no_grad():
            for p, c in boxed:
                p.clamp_(min=float(c.lower_bound.min()), max=float(c.upper_bound.max()))
    model.eval()


def acquisition(model: SingleTaskGP, U: torch.Tensor, best_f: torch.Tensor, settings: BOSettings,
                chunk: int | None = None) -> torch.Tensor:
    """log-EI (or UCB) of u [G, R, d] for each member → [G, R]; best_f [G] in standardised units.

    GPyTorch forms the joint covariance of the R test points; only its diagonal is needed, so R is
    split into chunks that keep that [G, R, R] block near 2.5·10⁵ entries (64 points at G = 64).
    """
    if chunk is None:
        chunk = max(64, int((2.5e5 / max(U.shape[0], 1)) ** 0.5))
    if U.shape[1] > chunk:
        return torch.cat([acquisition(model, U[:, i:i + chunk], best_f, settings, chunk)
                          for i in range(0, U.shape[1], chunk)], dim=1)
    post = model.posterior(U)
    mean = post.mean.squeeze(-1)
    sigma = post.variance.squeeze(-1).clamp_min(1e-12).sqrt()
    if settings.acquisition == "ucb":
        return mean + settings.ucb_beta ** 0.5 * sigma
    u = (mean - best_f.unsqueeze(-1)) / sigma
    return _log_ei_helper(u) + sigma.log()


def maximize_acquisition(model: SingleTaskGP, best_f: torch.Tensor, domain, gens: Sequence[torch.Generator],
                         settings: BOSettings) -> torch.Tensor:
    """Per member: best of ``raw_samples`` random points, ``restarts`` of them refined by Adam → [G, d]."""
    raw = torch.stack([domain.sample(settings.acq_opt.raw_samples, g) for g in gens])  # [G, R, d]
    with torch.no_grad():
        a = acquisition(model, raw, best_f, settings)
    k = min(settings.acq_opt.restarts, raw.shape[1])
    top = a.topk(k, dim=-1).indices
    starts = torch.gather(raw, 1, top.unsqueeze(-1).expand(-1, -1, raw.shape[-1])).clone()
    free = domain.free.to(starts.device)
    if settings.acq_opt.steps > 0 and bool(free.any()):
        x = starts.clone().requires_grad_(True)
        opt = torch.optim.Adam([x], lr=settings.acq_opt.lr)
        for _ in range(settings.acq_opt.steps):
            opt.zero_grad()
            (-acquisition(model, x, best_f, settings).sum()).backward()
            x.grad[..., ~free] = 0.0
            opt.step()
            with torch.no_grad():
                x.clamp_(0.0, 1.0)
        starts = domain.project(x.detach())
    with torch.no_grad():
        a = acquisition(model, starts, best_f, settings)
    best = a.argmax(-1)
    return starts[torch.arange(len(starts)), best]


def _numerical(exc: BaseException) -> bool:
    """A Cholesky / positive-definiteness failure (survivable), as opposed to a bug."""
    msg = str(exc).lower()
    return isinstance(exc, NotPSDError) or "cholesky" in msg or "positive definite" in msg or "singular" in msg


class BatchedBO:
    """Run ``members`` on one problem: ``objective(x_unit [B, d]) → y [B]`` (maximised)."""

    def __init__(self, objective: Callable[[torch.Tensor], torch.Tensor], domain, transform: PhiAugment,
                 members: Sequence[Member], settings: BOSettings,
                 initial: Callable[[int, int], torch.Tensor] | None = None,
                 repair: Callable[[torch.Tensor], torch.Tensor] | None = None):
        self.objective = objective
        self.domain = domain
        self.transform = transform
        self.members = list(members)
        self.settings = settings
        self.initial = initial  # optional (member index, trial) → fixed initial point, e.g. CNN top choices
        # optional proposals [B, d] → the points actually evaluated [B, d] (a known constraint: e.g. the robot's
        # planner moves a grasp it cannot plan to the nearest one it can); the GP sees the evaluated points
        self.repair = repair
        self.fallbacks = {"fit_jitter": 0, "fit_last_good": 0, "acq_random": 0}

    def run(self, progress: Callable[[int], None] | None = None) -> BOResult:
        s, d, B = self.settings, self.domain.dim, len(self.members)
        T = s.trials
        t0 = time.perf_counter()
        gens = [member_generators(m) for m in self.members]
        U = torch.zeros(B, T, d, dtype=torch.float64)
        Y = torch.zeros(B, T, dtype=torch.float64)
        used = np.full((B, T), "init", dtype=object)
        for t in range(s.n_init):
            for b in range(B):
                U[b, t] = self.initial(b, t) if self.initial is not None else self.domain.sample(1, gens[b][0])[0]
            Y[:, t] = self._evaluate(U[:, t])
            if progress:
                progress(t)
        gp = [b for b, m in enumerate(self.members) if m.method in GP_METHODS]
        rnd = [b for b, m in enumerate(self.members) if m.method == "random"]
        state: dict | None = None
        for t in range(s.n_init, T):
            x_next = torch.zeros(B, d, dtype=torch.float64)
            for b in rnd:
                x_next[b] = self.domain.sample(1, gens[b][1])[0]
                used[b, t] = "random"
            if gp:
                w = torch.zeros(len(gp), 2, dtype=torch.float64)
                for i, b in enumerate(gp):
                    m = self.members[b]
                    k = bak_draw(gens[b][2], s.p) if m.method == "bak" else m.method
                    w[i] = torch.tensor(method_weights(k))
                    used[b, t] = k
                x_next[gp], state = self._propose(U[gp, :t], Y[gp, :t], w, state, [gens[b][1] for b in gp],
                                                  steps=s.fit.steps_first if state is None else s.fit.steps)
            if self.repair is not None:
                x_next = self.repair(x_next).to(torch.float64)
            U[:, t] = x_next
            Y[:, t] = self._evaluate(x_next)
            if progress:
                progress(t)
        secs = time.perf_counter() - t0
        return BOResult(self.members, U, Y, used, dict(self.fallbacks), secs, secs / max(T - s.n_init, 1))

    def _evaluate(self, u: torch.Tensor) -> torch.Tensor:
        y = self.objective(u)
        if not torch.isfinite(y).all():
            raise ValueError("objective returned non-finite values")
        return y.to(torch.float64)

    def _propose(self, U: torch.Tensor, Y: torch.Tensor, w: torch.Tensor, state: dict | None,
                 gens: list[torch.Generator], steps: int) -> tuple[torch.Tensor, dict | None]:
        s = self.settings
        Ys = standardize(Y)
        model = build_model(U, Ys, self.transform, w, state, s.lengthscale, s.phi_lengthscale)
        try:
            fit_adam(model, steps, s.fit.lr)
        except RuntimeError as exc:  # NotPSDError is one
            if not _numerical(exc):
                raise
            self.fallbacks["fit_jitter"] += 1
            model = build_model(U, Ys, self.transform, w, state, s.lengthscale, s.phi_lengthscale)
            try:
                with gpytorch.settings.cholesky_jitter(float_value=1e-4, double_value=1e-6):
                    fit_adam(model, steps, s.fit.lr)
            except RuntimeError as exc2:
                if not _numerical(exc2):
                    raise
                self.fallbacks["fit_last_good"] += 1
                model = build_model(U, Ys, self.transform, w, state, s.lengthscale, s.phi_lengthscale)
                model.eval()
        new_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        best_f = Ys.max(-1).values
        try:
            with gpytorch.settings.cholesky_jitter(double_value=1e-8):
                x = maximize_acquisition(model, best_f, self.domain, gens, s)
        except RuntimeError as exc:
            if not _numerical(exc):
                raise
            self.fallbacks["acq_random"] += 1
            x = torch.stack([self.domain.sample(1, g)[0] for g in gens])
        return x, new_state
