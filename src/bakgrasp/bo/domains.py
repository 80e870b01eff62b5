"""Search domains in the unit cube: a continuous box, or a finite candidate set × continuous dimensions.

The BO engine works on u ∈ [0,1]^d; a domain says how to draw points, which coordinates may move
under gradient refinement of the acquisition, and how to snap a refined point back onto the domain.

* :class:`BoxDomain` — every coordinate continuous (the synthetic benchmarks).
* :class:`CandidateDomain` — the first k coordinates must be one of M given points (e.g. a surface point
  and its normal, already scaled to [0,1]); the remaining c are continuous (roll ψ, standoff d).  This is
  the grasp case: p restricted to candidate points with ζ̂ > 0.5, ψ and d within [min, max].
"""

from __future__ import annotations

import torch


class BoxDomain:
    def __init__(self, dim: int):
        self.dim = dim
        self.free = torch.ones(dim, dtype=torch.bool)

    def sample(self, n: int, generator: torch.Generator) -> torch.Tensor:
        return torch.rand(n, self.dim, generator=generator, dtype=torch.float64)

    def project(self, u: torch.Tensor) -> torch.Tensor:
        return u.clamp(0.0, 1.0)


class CandidateDomain:
    """u = [point (k dims, one of ``points`` [M, k] in [0,1]), continuous (c dims in [0,1])]."""

    def __init__(self, points: torch.Tensor, continuous: int):
        if points.ndim != 2 or len(points) == 0:
            raise ValueError(f"candidate points must be a non-empty [M, k] tensor, got shape {tuple(points.shape)}")
        if float(points.min()) < -1e-9 or float(points.max()) > 1 + 1e-9:
            raise ValueError("candidate points must be scaled to the unit cube")
        self.points = points.to(torch.float64)
        self.k = points.shape[1]
        self.c = int(continuous)
        self.dim = self.k + self.c
        self.free = torch.cat([torch.zeros(self.k, dtype=torch.bool), torch.ones(self.c, dtype=torch.bool)])

    def sample(self, n: int, generator: torch.Generator) -> torch.Tensor:
        idx = torch.randint(len(self.points), (n,), generator=generator)
        cont = torch.rand(n, self.c, generator=generator, dtype=torch.float64)
        return torch.cat([self.points[idx], cont], dim=-1)

    def grid(self, n: int) -> torch.Tensor:
        """Every candidate point × ``n`` evenly spaced values (ends included) per continuous dimension
        → [M · n^c, d]."""
        axes = [
            torch.linspace(0.0, 1.0, n, dtype=torch.float64) if n > 1 else torch.full((1,), 0.5, dtype=torch.float64)
            for _ in range(self.c)
        ]
        cont = torch.cartesian_prod(*axes).reshape(-1, self.c) if self.c else torch.zeros(1, 0, dtype=torch.float64)
        M, G = len(self.points), len(cont)
        return torch.cat([self.points.repeat_interleave(G, 0), cont.repeat(M, 1)], dim=-1)

    def project(self, u: torch.Tensor) -> torch.Tensor:
        head = u[..., : self.k]
        d2 = ((head.unsqueeze(-2) - self.points) ** 2).sum(-1)
        snapped = self.points[d2.argmin(-1)]
        return torch.cat([snapped, u[..., self.k :].clamp(0.0, 1.0)], dim=-1)

    def index_of(self, u: torch.Tensor) -> torch.Tensor:
        """Index of the candidate point each u [..., d] sits on."""
        d2 = ((u[..., : self.k].unsqueeze(-2) - self.points) ** 2).sum(-1)
        return d2.argmin(-1)
