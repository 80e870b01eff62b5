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

**πBO** members (``pibo``: k_SE; ``bak_pibo``: BAK's kernel draw) add ``(β/n) log π(u)`` to the log-EI
(:mod:`.prior`), π from the problem's prior score; they need a :class:`~.prior.RankPrior`.

**Ties** (``ties: uninformative``): a member whose two or more observations are all equal (three CNN choices that all
scored 2, say) has learnt nothing about where the objective is higher — standardising such data gives
all zeros and EI turns into pure variance, which drives trials to the domain's edges.  Such a member skips
the GP step: a πBO member takes its prior's best reference point not yet tried, any other member a
uniform random point (the least committed choice); the kernel logged is ``"tie"``.  ``standardize``
keeps the paper engine's behaviour.

Random-search members draw uniformly.  Every random choice of a member comes from generators seeded by
(seed, run) for the initial design (shared by all methods of a run: common random numbers) and by
(seed, run, method) for the rest, so a member's trajectory does not depend on which others share its batch.

Numerical robustness: a Cholesky/NotPSD failure while fitting is retried with 100× more jitter; if that
fails too the last good hyperparameters are kept; a failure in the acquisition falls back to a random
point. Each fallback is counted in :attr:`BOResult.fallbacks`.
"""

from __future__ import annotations

import base64
import contextlib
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
from threadpoolctl import threadpool_limits

from ..schema import PRIOR_METHODS, BOSettings
from .fused import FusedPosterior, fit_converged, idle_masks, refine_converged
from .kernels import GP_METHODS, METHODS, PhiAugment, SwitchKernel, bak_draw, method_weights
from .prior import RankPrior, prior_weight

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
        int(np.random.SeedSequence([m.seed, m.run, 1, METHOD_CODE[m.method]]).generate_state(1)[0])
    )
    bak = np.random.default_rng(np.random.SeedSequence([m.seed, m.run, 2]))
    return init, acq, bak


def standardize(Y: torch.Tensor) -> torch.Tensor:
    """Per member (row): (y − mean)/std, std := 1 when fewer than two points or constant."""
    mean = Y.mean(-1, keepdim=True)
    std = Y.std(-1, keepdim=True) if Y.shape[-1] > 1 else torch.ones_like(mean)
    std = torch.where(std > 1e-9, std, torch.ones_like(std))
    return (Y - mean) / std


def build_model(
    U: torch.Tensor,
    Ys: torch.Tensor,
    transform: PhiAugment,
    weights: torch.Tensor,
    state: dict | None = None,
    lengthscale: float | tuple[float, ...] | None = None,
    phi_lengthscale: float | None = None,
) -> SingleTaskGP:
    """A batched SingleTaskGP on u [G, n, d] → standardised y [G, n]; warm-started from ``state``."""
    G = U.shape[0]
    bs = torch.Size([G]) if U.ndim == 3 else torch.Size()
    kernel = SwitchKernel(
        U.shape[-1], transform.phi_lo.numel(), bs, lengthscale=lengthscale, phi_lengthscale=phi_lengthscale
    )
    model = SingleTaskGP(
        U,
        Ys.unsqueeze(-1),
        likelihood=get_gaussian_likelihood_with_lognormal_prior(bs),
        covar_module=kernel,
        input_transform=transform,
        outcome_transform=None,
    )
    model = model.to(U)
    if state is not None:
        model.load_state_dict(state, strict=False)
    kernel.set_weights(weights)
    return model


def fit_adam(model: SingleTaskGP, steps: int, lr: float) -> None:
    """Maximise the (batched) marginal likelihood plus priors with Adam; losses of members are summed.
    A member's idle sub-kernel (weight 0 this trial) is left as it was (:func:`idle_masks`)."""
    model.train()
    mll = ExactMarginalLogLikelihood(model.likelihood, model)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=lr)
    X = model.train_inputs[0]
    # BoTorch's priors use untransformed constraints (bounds on the raw value, meant for L-BFGS-B):
    # with Adam we project back onto them after every step.
    boxed = [
        (p, c)
        for _, p, c in model.named_parameters_and_constraints()
        if c is not None and not c.enforced and p.requires_grad
    ]
    idle = idle_masks(model)
    for _ in range(steps):
        opt.zero_grad()
        loss = -mll(model(X), model.train_targets).sum()
        loss.backward()
        for p, keep in idle:  # a kernel a member does not use this trial keeps its hyperparameters
            if p.grad is not None:
                p.grad.mul_(keep.reshape(-1, *[1] * (p.grad.dim() - 1)).to(p.grad))
        opt.step()
        with torch.no_grad():
            for p, c in boxed:
                p.clamp_(min=float(c.lower_bound.min()), max=float(c.upper_bound.max()))
    model.eval()


def fit_lbfgs(model: SingleTaskGP) -> None:
    """BoTorch's ``fit_gpytorch_mll`` (L-BFGS-B to convergence on the members' summed loss: separable, so each
    member reaches its own optimum); the members' idle sub-kernels are put back as they were."""
    # lazy: BoTorch takes ~2 s to import; only fitting and the optimiser need it
    from botorch.fit import fit_gpytorch_mll

    idle = [(p, keep, p.detach().clone()) for p, keep in idle_masks(model)]
    model.train()
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    with torch.no_grad():
        for p, keep, old in idle:
            k = keep.reshape(-1, *[1] * (p.dim() - 1)).to(p)
            p.copy_(k * p + (1 - k) * old)
    model.eval()


def acquisition(
    model: SingleTaskGP, U: torch.Tensor, best_f: torch.Tensor, settings: BOSettings, chunk: int | None = None
) -> torch.Tensor:
    """log-EI (or UCB) of u [G, R, d] for each member → [G, R]; best_f [G] in standardised units.

    GPyTorch forms the joint covariance of the R test points; only its diagonal is needed, so R is
    split into chunks that keep that [G, R, R] block near 2.5·10⁵ entries (64 points at G = 64).
    """
    if chunk is None:
        chunk = max(64, int((2.5e5 / max(U.shape[0], 1)) ** 0.5))
    if U.shape[1] > chunk:
        return torch.cat(
            [acquisition(model, U[:, i : i + chunk], best_f, settings, chunk) for i in range(0, U.shape[1], chunk)],
            dim=1,
        )
    post = model.posterior(U)
    return acquisition_value(post.mean.squeeze(-1), post.variance.squeeze(-1), best_f, settings)


def acquisition_value(
    mean: torch.Tensor, var: torch.Tensor, best_f: torch.Tensor, settings: BOSettings
) -> torch.Tensor:
    """log-EI (or UCB) [G, R] from the posterior mean and variance [G, R]; best_f [G]."""
    sigma = var.clamp_min(1e-12).sqrt()
    if settings.acquisition == "ucb":
        return mean + settings.ucb_beta**0.5 * sigma
    u = (mean - best_f.unsqueeze(-1)) / sigma
    return _log_ei_helper(u) + sigma.log()


def with_prior(a: torch.Tensor, U: torch.Tensor, w: torch.Tensor, prior: RankPrior) -> torch.Tensor:
    """πBO's objective log α + w · log π [G, R] at u [G, R, d]; log π (a rank over the prior's reference
    points) is computed only for the members whose weight w [G] is positive."""
    on = w > 0
    if not bool(on.any()):
        return a
    lp = torch.zeros_like(a)
    lp[on] = prior.log_pi(U[on])
    return a + w.unsqueeze(-1) * lp


def raw_points(domain, gens: Sequence[torch.Generator], settings: BOSettings) -> torch.Tensor:
    """The acquisition's starting points [G, R, d]: a candidate domain's grid when ``acq_opt.grid`` > 0
    (the same for every member), else ``raw_samples`` random points per member."""
    if settings.acq_opt.grid > 0 and hasattr(domain, "grid"):
        g = domain.grid(settings.acq_opt.grid)
        return g.unsqueeze(0).expand(len(gens), -1, -1)
    return torch.stack([domain.sample(settings.acq_opt.raw_samples, g) for g in gens])


def maximize_acquisition(
    model: SingleTaskGP,
    best_f: torch.Tensor,
    domain,
    gens: Sequence[torch.Generator],
    settings: BOSettings,
    prior: RankPrior | None = None,
    w_prior: torch.Tensor | None = None,
) -> torch.Tensor:
    """Per member: the best of the raw points (:func:`raw_points`), ``restarts`` of them refined by Adam
    → [G, d]; with ``prior``, the objective is log α + w_prior · log π (πBO; w_prior [G], 0 for others)."""
    use_prior = prior is not None and w_prior is not None and bool((w_prior > 0).any())

    def objective(U: torch.Tensor) -> torch.Tensor:
        a = acquisition(model, U, best_f, settings)
        return with_prior(a, U, w_prior, prior) if use_prior else a

    raw = raw_points(domain, gens, settings)
    with torch.no_grad():
        a = acquisition(model, raw, best_f, settings)
        if use_prior:  # the grid is shared: its log π once
            lp = prior.log_pi(raw[0]) if raw.stride(0) == 0 else prior.log_pi(raw)
            a = a + w_prior.unsqueeze(-1) * lp
    k = min(settings.acq_opt.restarts, raw.shape[1])
    top = a.topk(k, dim=-1).indices
    starts = torch.gather(raw, 1, top.unsqueeze(-1).expand(-1, -1, raw.shape[-1])).clone()
    free = domain.free.to(starts.device)
    if settings.acq_method == "converged" and bool(free.any()):
        post = FusedPosterior(model)

        def sub_objective(idx: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
            a = acquisition_value(*post(idx, X), best_f[idx], settings)
            return with_prior(a, X, w_prior[idx], prior) if use_prior else a

        with single_thread():
            starts = domain.project(refine_converged(sub_objective, starts, free))
    elif settings.acq_method == "lbfgs" and bool(free.any()):
        starts = domain.project(refine_lbfgs(objective, starts, free))
    elif settings.acq_opt.steps > 0 and bool(free.any()):
        x = starts.clone().requires_grad_(True)
        opt = torch.optim.Adam([x], lr=settings.acq_opt.lr)
        for _ in range(settings.acq_opt.steps):
            opt.zero_grad()
            (-objective(x).sum()).backward()
            x.grad[..., ~free] = 0.0
            opt.step()
            with torch.no_grad():
                x.clamp_(0.0, 1.0)
        starts = domain.project(x.detach())
    with torch.no_grad():
        a = objective(starts)
    best = a.argmax(-1)
    return starts[torch.arange(len(starts)), best]


def refine_lbfgs(
    objective: Callable[[torch.Tensor], torch.Tensor], starts: torch.Tensor, free: torch.Tensor
) -> torch.Tensor:
    """Each (member, start) of ``starts`` [G, R, d] climbed to a local maximum of ``objective`` ([G, R, d] → [G, R])
    over its free coordinates in [0, 1], each its own L-BFGS-B problem (BoTorch's batched L-BFGS-B, which
    ``gen_candidates_scipy`` uses for independent restarts).  An objective value depends only on its own point,
    so the summed objective's gradient is each problem's; the converged problems drop out of the batch (the
    batch is still evaluated whole, with the dropped ones at their start: cheaper than regrouping the GP)."""
    # lazy: BoTorch takes ~2 s to import; only fitting and the optimiser need it
    from botorch.optim.batched_lbfgs_b import fmin_l_bfgs_b_batched

    G, R, d = starts.shape
    x0 = starts.detach().reshape(G * R, d)
    cols = torch.nonzero(free).flatten()

    def f_and_grad(x: np.ndarray, batch_indices: list[int]) -> tuple[np.ndarray, np.ndarray]:
        idx = torch.as_tensor(batch_indices, dtype=torch.long)
        X = x0.clone()
        X[idx.unsqueeze(-1), cols] = torch.from_numpy(x).to(X)
        X.requires_grad_(True)
        value = objective(X.reshape(G, R, d)).reshape(G * R)
        (grad,) = torch.autograd.grad(-value.sum(), X)
        return (-value.detach()[idx]).numpy(), grad[idx][:, cols].numpy()

    xs, _, _ = fmin_l_bfgs_b_batched(
        f_and_grad, x0[:, cols].numpy().copy(), bounds=[(0.0, 1.0)] * len(cols), pass_batch_indices=True
    )
    out = x0.clone()
    out[:, cols] = torch.as_tensor(np.asarray(xs), dtype=out.dtype).reshape(G * R, len(cols))
    return out.reshape(G, R, d)


@contextlib.contextmanager
def single_thread():
    """torch and BLAS on one thread inside the block.  The converged fit and acquisition alternate small
    batched tensor programs with SciPy's per-problem L-BFGS-B steps; a second torch thread only contends with
    them (measured here: a 4-member fit 0.33 s on one thread, 1.9 s on two), and SciPy's OpenBLAS threads,
    spinning for each tiny ``setulb`` call, made it cost 1.4 ms instead of 5 µs while another process kept
    the cores busy (BoTorch's ``gen_candidates_scipy`` limits BLAS the same way)."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        torch.set_num_threads(old)


@contextlib.contextmanager
def float64_default():
    """torch's default dtype float64 inside the block, restored after."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


def _json_values(v: torch.Tensor) -> list:
    """A tensor's values for strict JSON: non-finite ones (a constraint's infinite bound) as "inf"/"-inf"/"nan"."""
    return [x if np.isfinite(x) else str(x) for x in v.detach().flatten().double().tolist()]


def _torch_gen_state(g: torch.Generator) -> str:
    return base64.b64encode(g.get_state().numpy().tobytes()).decode("ascii")


def _torch_gen_tensor(text: str) -> torch.Tensor:
    return torch.frombuffer(bytearray(base64.b64decode(text)), dtype=torch.uint8)


def _numerical(exc: BaseException) -> bool:
    """A Cholesky / positive-definiteness failure (survivable), as opposed to a bug."""
    msg = str(exc).lower()
    return isinstance(exc, NotPSDError) or "cholesky" in msg or "positive definite" in msg or "singular" in msg


class BatchedBO:
    """Run ``members`` on one problem: ``objective(x_unit [B, d]) → y [B]`` (maximised).

    Two ways to drive it: :meth:`run` (the objective is a function: benchmarks, the emulator's batch), or
    ask/tell — :meth:`ask` gives every member's next point, :meth:`tell` takes the points actually evaluated
    and their values (a robot, a person scoring 0–4).  :meth:`state_dict` / :meth:`load_state_dict` carry
    everything the next :meth:`ask` depends on (data, the generators' states, the GP's warm start, a pending
    proposal), so a restored engine continues exactly where the saved one stopped."""

    def __init__(
        self,
        objective: Callable[[torch.Tensor], torch.Tensor] | None,
        domain,
        transform: PhiAugment,
        members: Sequence[Member],
        settings: BOSettings,
        initial: Callable[[int, int], torch.Tensor] | None = None,
        repair: Callable[[torch.Tensor], torch.Tensor] | None = None,
        prior: RankPrior | None = None,
    ):
        self.objective = objective
        self.prior = prior  # πBO members' π (module docstring)
        if prior is None and any(m.method in PRIOR_METHODS for m in members):
            raise ValueError(f"methods {', '.join(PRIOR_METHODS)} need a prior (the problem's prior score)")
        self.domain = domain
        self.transform = transform
        self.members = list(members)
        self.settings = settings
        self.initial = initial  # optional (member index, trial) → fixed initial point, e.g. CNN top choices
        # optional proposals [B, d] → the points actually evaluated [B, d] (a known constraint: e.g. the robot's
        # planner moves a grasp it cannot plan to the nearest one it can); the GP sees the evaluated points
        self.repair = repair
        self.fallbacks = {"fit_jitter": 0, "fit_last_good": 0, "acq_random": 0, "ties": 0}
        B, d, T = len(self.members), domain.dim, settings.trials
        self.gens = [member_generators(m) for m in self.members]
        self.U = torch.zeros(B, T, d, dtype=torch.float64)
        self.Y = torch.zeros(B, T, dtype=torch.float64)
        self.used = np.full((B, T), "init", dtype=object)
        self.t = 0  # trials told
        self.gp_state: dict | None = None  # the last fit's hyperparameters (warm start of the next)
        self.pending: tuple[torch.Tensor, list[str]] | None = None  # asked, not yet told
        self.seconds = 0.0

    @property
    def done(self) -> bool:
        return self.t >= self.settings.trials

    def ask(self) -> tuple[torch.Tensor, list[str]]:
        """(every member's next point [B, d] as proposed — before any repair —, the kernel each used:
        "init" | "random" | "se" | "phi" | "sum"); asking again before a tell returns the same proposal.
        Computed with float64 as torch's default dtype whatever the caller's (the GP's priors and constants
        are built in the default dtype: a float32 default would round them, and a session resumed in
        another process would drift)."""
        with float64_default():
            return self._ask()

    def _ask(self) -> tuple[torch.Tensor, list[str]]:
        if self.pending is not None:
            return self.pending[0].clone(), list(self.pending[1])
        if self.done:
            raise RuntimeError(f"all {self.settings.trials} trials are told")
        t0 = time.perf_counter()
        s, d, B, t = self.settings, self.domain.dim, len(self.members), self.t
        x_next = torch.zeros(B, d, dtype=torch.float64)
        kinds = ["init"] * B
        if t < s.n_init:
            for b in range(B):
                x_next[b] = (
                    self.initial(b, t) if self.initial is not None else self.domain.sample(1, self.gens[b][0])[0]
                )
        else:
            gp = [b for b, m in enumerate(self.members) if m.method in GP_METHODS]
            for b, m in enumerate(self.members):
                if m.method == "random":
                    x_next[b] = self.domain.sample(1, self.gens[b][1])[0]
                    kinds[b] = "random"
            if gp:
                w = torch.zeros(len(gp), 2, dtype=torch.float64)
                w_prior = torch.zeros(len(gp), dtype=torch.float64)
                beta = s.prior.beta or s.trials / 10.0
                for i, b in enumerate(gp):
                    m = self.members[b]
                    k = (
                        bak_draw(self.gens[b][2], s.p)
                        if m.method in ("bak", "bak_pibo")
                        else "se"
                        if m.method == "pibo"
                        else m.method
                    )
                    w[i] = torch.tensor(method_weights(k))
                    kinds[b] = k
                    if m.method in PRIOR_METHODS:
                        w_prior[i] = prior_weight(beta, t - s.n_init + 1)
                steps = s.fit.steps_first if self.gp_state is None else s.fit.steps
                x_next[gp], self.gp_state = self._propose(
                    self.U[gp, :t],
                    self.Y[gp, :t],
                    w,
                    self.gp_state,
                    [self.gens[b][1] for b in gp],
                    steps=steps,
                    w_prior=w_prior,
                )
                if s.ties == "uninformative" and t >= 2:  # one observation is a start, not a tie
                    for b in gp:
                        if float(self.Y[b, :t].max() - self.Y[b, :t].min()) <= 1e-12:
                            x_next[b] = self._uninformed(b, t)
                            kinds[b] = "tie"
                            self.fallbacks["ties"] += 1
        self.pending = (x_next, kinds)
        self.seconds += time.perf_counter() - t0
        return x_next.clone(), list(kinds)

    def tell(self, x: torch.Tensor, y: torch.Tensor) -> None:
        """The points evaluated for the pending proposal [B, d] (the proposal, or where a repair moved it)
        and their objective values [B] (finite)."""
        if self.pending is None:
            raise RuntimeError("tell without ask: ask for the next points first")
        y = torch.as_tensor(y, dtype=torch.float64).reshape(-1)
        x = torch.as_tensor(x, dtype=torch.float64).reshape(len(self.members), self.domain.dim)
        if len(y) != len(self.members):
            raise ValueError(f"tell: {len(y)} values for {len(self.members)} members")
        if not torch.isfinite(y).all():
            raise ValueError("objective returned non-finite values")
        self.U[:, self.t] = x
        self.Y[:, self.t] = y
        self.used[:, self.t] = self.pending[1]
        self.t += 1
        self.pending = None

    def run(self, progress: Callable[[int], None] | None = None) -> BOResult:
        """Every remaining trial with ``objective`` (repairing proposals after the initial design)."""
        s = self.settings
        t0 = time.perf_counter()
        while not self.done:
            x, _ = self.ask()
            if self.repair is not None and self.t >= s.n_init:
                x = self.repair(x).to(torch.float64)
            self.tell(x, self._evaluate(x))
            if progress:
                progress(self.t - 1)
        return self.result(time.perf_counter() - t0)

    def result(self, seconds: float | None = None) -> BOResult:
        s = self.settings
        secs = self.seconds if seconds is None else seconds
        return BOResult(
            self.members,
            self.U[:, : self.t],
            self.Y[:, : self.t],
            self.used[:, : self.t],
            dict(self.fallbacks),
            secs,
            secs / max(s.trials - s.n_init, 1),
        )

    # ------------------------------------------------------------------ persistence

    def state_dict(self) -> dict:
        """Everything :meth:`ask` depends on, as JSON-ready values (floats round-trip exactly)."""
        return {
            "t": self.t,
            "U": self.U[:, : self.t].tolist(),
            "Y": self.Y[:, : self.t].tolist(),
            "used": self.used[:, : self.t].tolist(),
            "fallbacks": dict(self.fallbacks),
            "gp_state": None
            if self.gp_state is None
            else {
                k: {"shape": list(v.shape), "dtype": str(v.dtype).removeprefix("torch."), "values": _json_values(v)}
                for k, v in self.gp_state.items()
            },
            "generators": [
                [_torch_gen_state(g0), _torch_gen_state(g1), g2.bit_generator.state] for g0, g1, g2 in self.gens
            ],
            "pending": None
            if self.pending is None
            else {"x": self.pending[0].tolist(), "kernels": list(self.pending[1])},
        }

    def load_state_dict(self, state: dict) -> None:
        t = int(state["t"])
        B = len(self.members)
        if len(state["generators"]) != B or t > self.settings.trials:
            raise ValueError(
                f"BO state of {len(state['generators'])} members at trial {t} does not fit "
                f"{B} members × {self.settings.trials} trials"
            )
        self.t = t
        if t:
            self.U[:, :t] = torch.tensor(state["U"], dtype=torch.float64)
            self.Y[:, :t] = torch.tensor(state["Y"], dtype=torch.float64)
            self.used[:, :t] = np.asarray(state["used"], dtype=object)
        self.fallbacks = dict(state["fallbacks"])
        gs = state["gp_state"]
        self.gp_state = (
            None
            if gs is None
            else {
                k: torch.tensor([float(x) for x in v["values"]], dtype=getattr(torch, v["dtype"])).reshape(v["shape"])
                for k, v in gs.items()
            }
        )
        for (g0, g1, g2), (s0, s1, s2) in zip(self.gens, state["generators"]):
            g0.set_state(_torch_gen_tensor(s0))
            g1.set_state(_torch_gen_tensor(s1))
            g2.bit_generator.state = s2
        p = state["pending"]
        self.pending = None if p is None else (torch.tensor(p["x"], dtype=torch.float64), list(p["kernels"]))

    def _uninformed(self, b: int, t: int) -> torch.Tensor:
        """A tied member's next point (module docstring): its prior's best untried reference point (πBO),
        else uniform random."""
        if self.members[b].method in PRIOR_METHODS:
            ref = self.prior.reference
            with torch.no_grad():
                lp = self.prior.log_pi(ref)
            tried = (torch.cdist(ref, self.U[b, :t]) < 1e-6).any(-1)
            lp = torch.where(tried, torch.full_like(lp, -torch.inf), lp)
            return ref[int(lp.argmax())].clone()
        return self.domain.sample(1, self.gens[b][1])[0]

    def _evaluate(self, u: torch.Tensor) -> torch.Tensor:
        y = self.objective(u)
        if not torch.isfinite(y).all():
            raise ValueError("objective returned non-finite values")
        return y.to(torch.float64)

    def _propose(
        self,
        U: torch.Tensor,
        Y: torch.Tensor,
        w: torch.Tensor,
        state: dict | None,
        gens: list[torch.Generator],
        steps: int,
        w_prior: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict | None]:
        s = self.settings
        Ys = standardize(Y)

        def fresh():  # the model from the last good state (a failed fit leaves its hyperparameters anywhere)
            return build_model(U, Ys, self.transform, w, state, s.lengthscale, s.phi_lengthscale)

        model = fresh()
        try:
            if s.fit_method == "converged":
                with single_thread():
                    fit_converged(model)
            elif s.fit_method == "lbfgs":
                fit_lbfgs(model)
            else:
                fit_adam(model, steps, s.fit.lr)
        except RuntimeError as exc:  # NotPSDError is one
            if not _numerical(exc):
                raise
            self.fallbacks["fit_jitter"] += 1
            model = fresh()
            try:
                with gpytorch.settings.cholesky_jitter(float_value=1e-4, double_value=1e-6):
                    fit_adam(model, steps, s.fit.lr)
            except RuntimeError as exc2:
                if not _numerical(exc2):
                    raise
                self.fallbacks["fit_last_good"] += 1
                model = fresh()
                model.eval()
        new_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        best_f = Ys.max(-1).values
        try:
            with gpytorch.settings.cholesky_jitter(double_value=1e-8):
                x = maximize_acquisition(model, best_f, self.domain, gens, s, self.prior, w_prior)
        except RuntimeError as exc:
            if not _numerical(exc):
                raise
            self.fallbacks["acq_random"] += 1
            x = torch.stack([self.domain.sample(1, g)[0] for g in gens])
        return x, new_state
