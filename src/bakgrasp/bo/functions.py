"""The paper's synthetic benchmarks (Sec. 4.1) with their warpings φ, on BoTorch's test functions.

Ackley (a = 20, b = 0.2, c = 2π)::

    f_AC(x) = −a·exp(−b·sqrt(mean x²)) − exp(mean cos(c·x)) + a + e
    φ(x)    = [ −b·sqrt(mean x²),  mean cos(c·x) ]

Rastrigin (a = 10, c = 2)::

    f_RA(x) = Σ x² − Σ a·cos(cπx) + a·d
    φ(x)    = [ Σ x²,  Σ a·cos(cπx) ]

Both are costs (minimum 0 at x = 0), and each is a function of its φ (``cost_from_phi``): with a degraded φ
that function is the simulator's cost, whose ranking is πBO's prior (:mod:`.prior`).  The values come from
``botorch.test_functions`` (a test checks
them against the formulas above).  ``get(name)`` returns a :class:`Benchmark` with bounds, optimum and φ.

Branin with a low-fidelity φ (beyond the paper: φ informs f but does not determine it)::

    f(x)  = Branin (BoTorch's; x1 ∈ [−5, 10], x2 ∈ [0, 15]; minimum 0.397887 at three points)
    φ(x)  = [ AugmentedBranin(x, s) ]  — BoTorch's multi-fidelity Branin at fidelity s (s = 1 is f)

``branin_fid50`` (s = 0.5) and ``branin_fid0`` (s = 0): a simulator whose cost is a biased, smooth
approximation of f, so no function of φ is f.  Their quality, declared before any BO run on them, is
measured by ``scripts/bo_proxies.py`` (``reports/declared/bo_proxies.json``, docs/bo.md).

φ variants for the quality study (``phi_variant``): ``exact``; ``noisy`` — φ plus a smooth,
deterministic random field (random Fourier features, amplitude ``noise`` × the spread of φ over the
domain), a simulator whose error is a fixed function of x; ``biased`` — φ computed about a centre shifted
by ``shift`` × the half-width, so the simulator's optimum is not reality's; ``misleading`` — φ about a
centre near a corner (``0.8`` × half-width), where the true cost is high, so φ ranks a wrong region best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch
from botorch.test_functions import Ackley, Branin, Rastrigin
from botorch.test_functions.multi_fidelity import AugmentedBranin
from botorch.test_functions.synthetic import SyntheticTestFunction
from torch.quasirandom import SobolEngine

from ..schema import BENCHMARKS, PHI_VARIANTS  # noqa: F401 — the names config may use
from .domains import BoxDomain
from .kernels import PhiAugment

Tensor = torch.Tensor


def ackley_phi(x: Tensor, b: float = 0.2, c: float = 2 * math.pi) -> Tensor:
    """[−b·sqrt(mean x²), mean cos(c x)] on [..., d] → [..., 2] (sqrt kept differentiable at 0)."""
    r = torch.sqrt(torch.mean(x * x, dim=-1).clamp_min(1e-18))
    return torch.stack([-b * r, torch.mean(torch.cos(c * x), dim=-1)], dim=-1)


def rastrigin_phi(x: Tensor, a: float = 10.0, c: float = 2.0) -> Tensor:
    """[Σ x², Σ a·cos(cπx)] on [..., d] → [..., 2]."""
    return torch.stack([torch.sum(x * x, dim=-1), torch.sum(a * torch.cos(c * math.pi * x), dim=-1)], dim=-1)


@dataclass(frozen=True)
class Benchmark:
    """A cost to minimise on a box, with its optimum and its informed feature map φ."""

    name: str
    dim: int
    lower: float
    upper: float
    function: SyntheticTestFunction
    phi: Callable[[Tensor], Tensor]
    cost_from_phi: Callable[[Tensor], Tensor]  # f as a function of φ: a simulator's cost given its φ
    optimum: float = 0.0
    box: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # per-dimension bounds (else lower, upper)

    @property
    def bounds(self) -> Tensor:
        """[2, d] lower/upper bounds (float64)."""
        if self.box is not None:
            return torch.tensor(self.box, dtype=torch.float64)
        return torch.tensor([[self.lower] * self.dim, [self.upper] * self.dim], dtype=torch.float64)

    def __call__(self, x: Tensor) -> Tensor:
        """Cost f(x) for x [..., d] → [...]."""
        return self.function.evaluate_true(x)

    def regret(self, cost: Tensor) -> Tensor:
        return cost - self.optimum


def ackley_cost(p: Tensor, a: float = 20.0) -> Tensor:
    """f_AC from its φ [..., 2]: −a·exp(φ1) − exp(φ2) + a + e."""
    return -a * torch.exp(p[..., 0]) - torch.exp(p[..., 1]) + a + math.e


def rastrigin_cost(p: Tensor, dim: int, a: float = 10.0) -> Tensor:
    """f_RA from its φ [..., 2]: φ1 − φ2 + a·d."""
    return p[..., 0] - p[..., 1] + a * dim


def _ackley(name: str, dim: int, half: float) -> Benchmark:
    fn = Ackley(dim=dim, bounds=[(-half, half)] * dim)
    return Benchmark(name, dim, -half, half, fn, ackley_phi, ackley_cost)


def _rastrigin(name: str, dim: int, half: float) -> Benchmark:
    fn = Rastrigin(dim=dim, bounds=[(-half, half)] * dim)
    return Benchmark(name, dim, -half, half, fn, rastrigin_phi, lambda p: rastrigin_cost(p, dim))


def _branin(name: str, fidelity: float) -> Benchmark:
    low = AugmentedBranin()

    def phi(x: Tensor) -> Tensor:  # the simulator's cost at the fidelity, as a 1-D feature
        return low.evaluate_true(torch.cat([x, torch.full_like(x[..., :1], fidelity)], -1)).unsqueeze(-1)

    fn = Branin()
    box = tuple(tuple(float(v) for v in b) for b in fn.bounds.tolist())
    return Benchmark(name, 2, -5.0, 15.0, fn, phi, lambda p: p[..., 0], float(fn.optimal_value), box)


_REGISTRY: dict[str, Callable[[], Benchmark]] = {
    "ackley2d": lambda: _ackley("ackley2d", 2, 10.0),
    "ackley2d_far": lambda: _ackley("ackley2d_far", 2, 100.0),
    "ackley10d": lambda: _ackley("ackley10d", 10, 10.0),
    "rastrigin10d": lambda: _rastrigin("rastrigin10d", 10, 5.0),
    "branin_fid50": lambda: _branin("branin_fid50", 0.5),
    "branin_fid0": lambda: _branin("branin_fid0", 0.0),
}
NAMES: tuple[str, ...] = tuple(_REGISTRY)
assert NAMES == BENCHMARKS, "bakgrasp.schema.BENCHMARKS must list the registry"


def get(name: str) -> Benchmark:
    """The benchmark called ``name`` (:data:`NAMES`)."""
    try:
        return _REGISTRY[name]()
    except KeyError:
        raise KeyError(f"unknown benchmark {name!r} (known: {', '.join(NAMES)})") from None


class FourierField:
    """A smooth deterministic random field R^d → R^m: sqrt(2/F)·Σ cos(ω·x/ℓ + β) (random Fourier features)."""

    def __init__(self, dim: int, out: int, lengthscale: float, features: int = 64, seed: int = 0):
        g = torch.Generator().manual_seed(int(seed))
        self.w = torch.randn(out, features, dim, generator=g, dtype=torch.float64) / lengthscale
        self.b = 2 * math.pi * torch.rand(out, features, generator=g, dtype=torch.float64)
        self.scale = math.sqrt(2.0 / features)

    def __call__(self, x: Tensor) -> Tensor:
        proj = torch.einsum("...d,ofd->...of", x, self.w.to(x)) + self.b.to(x)
        return self.scale * torch.cos(proj).sum(-1)


def phi_spread(bench: Benchmark, n: int = 4096, seed: int = 0) -> tuple[Tensor, Tensor]:
    """(min, max) of φ over a Sobol sample of the domain: the normalisation of φ to [0, 1]."""
    u = SobolEngine(bench.dim, scramble=True, seed=seed).draw(n, dtype=torch.float64)
    x = bench.bounds[0] + u * (bench.bounds[1] - bench.bounds[0])
    p = bench.phi(x)
    return p.min(0).values, p.max(0).values


def make_phi(
    bench: Benchmark, variant: str = "exact", *, noise: float = 0.3, shift: float = 0.3, seed: int = 0
) -> Callable[[Tensor], Tensor]:
    """φ for the quality study (module docstring); every variant is a deterministic function of x."""
    half = (bench.bounds[1] - bench.bounds[0]) / 2.0  # per dimension
    if variant == "exact":
        return bench.phi
    if variant == "noisy":
        lo, hi = phi_spread(bench)
        field = FourierField(bench.dim, lo.numel(), lengthscale=0.1 * float(half.mean()), seed=seed)
        amp = noise * (hi - lo)
        return lambda x: bench.phi(x) + amp.to(x) * field(x)
    if variant in ("biased", "misleading"):
        k = shift if variant == "biased" else 0.8
        g = torch.Generator().manual_seed(int(seed))
        direction = torch.where(torch.rand(bench.dim, generator=g) < 0.5, -1.0, 1.0).double()
        centre = k * half * direction
        return lambda x: bench.phi(x - centre.to(x))
    raise KeyError(f"unknown phi variant {variant!r} (known: {', '.join(PHI_VARIANTS)})")


def box_problem(
    name: str, phi: Callable[[Tensor], Tensor] | None = None
) -> tuple[Callable[[Tensor], Tensor], BoxDomain, PhiAugment, Benchmark]:
    """A benchmark as the BO engine (and the per-run loop) sees it: the objective on the unit cube to
    maximise (−cost), the domain, the φ input transform — ``phi`` (default the exact φ) normalised by the
    exact φ's spread, so that every φ variant has the same scale — and the benchmark itself."""
    bench = get(name)
    lo, hi = phi_spread(bench)
    transform = PhiAugment(bench.phi if phi is None else phi, bench.bounds, lo, hi)

    def objective(u: Tensor) -> Tensor:
        return -bench(transform.to_domain(u))

    return objective, BoxDomain(bench.dim), transform, bench
