"""πBO's prior over where the optimum lies (Hvarfner et al., ICLR 2022), from a prior *score*.

A problem supplies a score s(u) — higher where it believes the optimum is: the CNN's ζ̂·ξ̂2 of a grasp,
or minus the simulator's cost of a synthetic benchmark.  Scores of different problems live on different
scales, so the prior uses only their ranks:

    F(s)      = the fraction of ``reference`` points scoring below s (piecewise linear, so differentiable)
    log π(u)  = κ · (F(s(u)) − 1)        ∈ [−κ, 0]  (the best point is e^κ times as likely as the worst)

and πBO maximises ``log α(u) + (β / n) · log π(u)`` — α the acquisition (log-EI here), n the BO iteration
(1 for the first proposal after the initial design): the prior leads early and fades as data arrive, so a
misleading prior costs a few trials rather than the run.  β defaults to trials / 10 (the paper's choice).
"""

from __future__ import annotations

from typing import Callable

import torch


class RankPrior:
    """log π(u) [...] of points u [..., d] from ``score`` (u [..., d] → s [...]) and reference points [R, d]."""

    def __init__(self, score: Callable[[torch.Tensor], torch.Tensor], reference: torch.Tensor, kappa: float):
        self.score = score
        self.kappa = float(kappa)
        with torch.no_grad():
            ref = score(reference).reshape(-1).to(torch.float64)
        self.sorted = torch.sort(ref).values
        self.reference = reference

    def rank(self, s: torch.Tensor) -> torch.Tensor:
        """F(s) ∈ [0, 1]: the share of reference scores below s, linear between neighbouring ones."""
        ref = self.sorted.to(s)
        n = len(ref)
        if n == 1:
            return torch.ones_like(s)
        i = torch.searchsorted(ref, s.detach().contiguous()).clamp(1, n - 1)
        lo, hi = ref[i - 1], ref[i]
        frac = ((s - lo) / (hi - lo).clamp_min(1e-12)).clamp(0.0, 1.0)
        return ((i - 1).to(s) + frac) / (n - 1)

    def log_pi(self, u: torch.Tensor) -> torch.Tensor:
        return self.kappa * (self.rank(self.score(u).to(u)) - 1.0)


def prior_weight(beta: float, iteration: int) -> float:
    """πBO's exponent β / n at BO iteration n ≥ 1 (0 before the first)."""
    return float(beta) / iteration if iteration >= 1 else 0.0
