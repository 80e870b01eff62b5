"""Pair-level inference for the emulation study: units cluster by their object–task pair (#31).

A unit is one (draw, pair); its runs share a scene and the units of one pair share the object, the task and
the network's candidates, so a study of 16 pairs × 12 draws holds 16 independent clusters, not 192
independent units.  Everything here takes per-unit success rates ``rate`` [units] (or two methods' rates on
the same units) and each unit's pair ``pairs`` [units].

* :func:`cluster_bootstrap` — the two-stage bootstrap: the pairs with replacement, then within each drawn
  pair its units with replacement; the statistic is the mean over the resampled units.  A percentile
  interval of a method's success or of a paired difference.
* :func:`signflip_p` — the pair-level randomisation test of a paired difference: under H0 (the two methods'
  labels exchangeable within a unit) every pair's mean difference is as likely negated; the p-value is the
  share of the 2^P sign patterns (all of them up to 16 pairs, else a seeded sample) whose mean is at least as
  extreme.  One-sided (``greater``: the first method better) or two-sided.
* :func:`pair_level` — both, per method and against the reference methods (Holm-adjusted), for the study's
  summary.
* :func:`simulate_power` / :func:`draws_for_power` — power by simulation under a model fitted to the dev
  draws: pair j's success logit ~ N(μ, τ²), a draw's effect on the pair ~ N(0, σ²), shared by the two methods
  (the common random numbers: same scenes, same placements), the runs Bernoulli; the second method's
  probability is the first's plus δ, plus — fitted on paired dev draws by :func:`fit_paired_model` — the
  pair's own departure from δ ~ N(0, τ_e²) and the draw's ~ N(0, σ_e²) (methods that differ by pair: a
  sign-flip test over 16 pairs is limited by τ_e however many draws).  Each simulated study is judged by
  the declared test (sign-flip at α).
"""

from __future__ import annotations

import functools
import itertools
from typing import Any, Literal, Sequence

import numpy as np
from scipy.special import expit, logit

Alternative = Literal["greater", "two-sided"]


def _groups(pairs: Sequence[str]) -> list[np.ndarray]:
    """The unit indices of each pair, in first-seen order."""
    keys = list(dict.fromkeys(pairs))
    arr = np.asarray(pairs, dtype=object)
    return [np.flatnonzero(arr == k) for k in keys]


def pair_means(x: np.ndarray, pairs: Sequence[str]) -> np.ndarray:
    """The mean of ``x`` [units] over each pair's units → [pairs]."""
    x = np.asarray(x, dtype=np.float64)
    return np.array([x[g].mean() for g in _groups(pairs)])


def cluster_bootstrap(
    x: np.ndarray, pairs: Sequence[str], resamples: int = 4000, seed: int = 0, level: float = 0.95
) -> tuple[float, list[float]]:
    """(mean of ``x`` over units, its two-stage bootstrap percentile interval: pairs, then units within)."""
    x = np.asarray(x, dtype=np.float64)
    groups = _groups(pairs)
    rng = np.random.default_rng(seed)
    drawn = rng.integers(0, len(groups), size=(resamples, len(groups)))
    sizes = {len(g) for g in groups}
    if len(sizes) == 1:  # every pair has as many units (the study's design): one vectorised draw
        (u,) = sizes
        table = x[np.stack(groups)]  # [pairs, u]
        stats = table[drawn[..., None], rng.integers(0, u, size=(resamples, len(groups), u))].mean(axis=(1, 2))
    else:
        stats = np.array(
            [np.concatenate([x[rng.choice(groups[j], size=len(groups[j]))] for j in row]).mean() for row in drawn]
        )
    a = (1 - level) / 2
    return float(x.mean()), [float(v) for v in np.quantile(stats, [a, 1 - a])]


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment of p-values (family-wise error control; statsmodels' ``multipletests``)."""
    # lazy: statsmodels takes ~1.3 s to import; only the study's statistics need it
    from statsmodels.stats.multitest import multipletests

    return multipletests(np.asarray(p, dtype=np.float64), method="holm")[1].tolist() if len(p) else []


def pair_level(
    rate: dict[str, np.ndarray],
    pairs: Sequence[str],
    seed: int,
    refs: Sequence[str] = ("topk", "random"),
    primary: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """Per method its success (the mean per-unit rate) with the pair-level interval; against each of ``refs``
    the mean paired difference, its pair-level interval and the two-sided sign-flip p over the pairs'
    mean differences, Holm-adjusted across the methods of one comparison — the secondary family, which
    leaves out the ``primary`` (method, versus) comparison (:func:`primary_test` judges that one)."""
    out: dict[str, Any] = {"pairs": len(set(pairs)), "methods": {}}
    for m, r in rate.items():
        mean, ci = cluster_bootstrap(r, pairs, seed=seed)
        out["methods"][m] = {"success": round(mean, 4), "ci95": [round(v, 4) for v in ci]}
    for ref in [r for r in refs if r in rate]:
        others = [m for m in rate if m != ref and not (ref == "random" and m == "topk")]
        family = [m for m in others if (m, ref) != primary]
        ps = {}
        for m in others:
            d = rate[m] - rate[ref]
            mean, ci = cluster_bootstrap(d, pairs, seed=seed)
            ps[m] = signflip_p(pair_means(d, pairs))
            out["methods"][m][f"vs_{ref}"] = {"diff": round(mean, 4), "ci95": [round(v, 4) for v in ci]}
        for m, p_adj in zip(family, holm([ps[m] for m in family])):
            out["methods"][m][f"vs_{ref}"].update(p=round(float(p_adj), 5), p_unadjusted=round(ps[m], 5))
        if primary is not None and primary[1] == ref and primary[0] in ps:
            out["methods"][primary[0]][f"vs_{ref}"].update(p_unadjusted=round(ps[primary[0]], 5), primary=True)
    return out


def primary_test(
    rate: dict[str, np.ndarray],
    pairs: Sequence[str],
    method: str,
    versus: str,
    alternative: Alternative,
    alpha: float,
    seed: int,
) -> dict[str, Any]:
    """The declared primary hypothesis: ``method`` against ``versus`` on per-unit success rates — the mean
    paired difference, its pair-level bootstrap interval, the pair-level sign-flip p (the declared
    ``alternative``, not adjusted: it is the one primary test) and the verdict it reads."""
    d = np.asarray(rate[method], dtype=np.float64) - np.asarray(rate[versus], dtype=np.float64)
    mean, ci = cluster_bootstrap(d, pairs, seed=seed)
    p = signflip_p(pair_means(d, pairs), alternative)
    if p <= alpha and mean > 0:
        verdict = f"{method} better than {versus}"
    elif p <= alpha and mean < 0 and alternative == "two-sided":
        verdict = f"{method} worse than {versus}"
    else:
        verdict = f"no difference detected at alpha = {alpha}"
    return {
        "hypothesis": f"{method} vs {versus}: success within the trials ({alternative}, pair-level sign-flip)",
        "diff": round(mean, 4),
        "ci95": [round(v, 4) for v in ci],
        "p": round(p, 5),
        "alpha": alpha,
        "pairs": len(set(pairs)),
        "units": int(len(d)),
        "verdict": verdict,
    }


def signflip_p(
    d_pairs: np.ndarray, alternative: Alternative = "two-sided", exact_max: int = 16, seed: int = 0
) -> float:
    """The pair-level sign-flip p of mean(d_pairs) (module docstring); 1.0 when every difference is 0."""
    d = np.asarray(d_pairs, dtype=np.float64)
    if not np.any(d != 0):
        return 1.0
    if len(d) <= exact_max:
        signs = _all_signs(len(d))
    else:
        signs = np.random.default_rng(seed).choice((1.0, -1.0), size=(2**16, len(d)))
        signs[0] = 1.0  # the observed pattern counts
    null = signs @ d / len(d)
    obs, tol = d.mean(), 1e-12
    if alternative == "greater":
        return float(np.mean(null >= obs - tol))
    return float(np.mean(np.abs(null) >= abs(obs) - tol))


@functools.lru_cache(maxsize=8)
def _all_signs(n: int) -> np.ndarray:
    """Every ±1 pattern of n pairs, [2^n, n] (the first all +1)."""
    return np.array(list(itertools.product((1.0, -1.0), repeat=n)))


def fit_dev_model(rate: np.ndarray, pairs: Sequence[str], runs: int) -> dict[str, float]:
    """μ, τ and σ of the power model (module docstring) from one method's dev per-unit rates, by moments on
    the logit scale (rates shrunk by half a run from 0 and 1): τ² the variance of the pair means less their
    within-pair share, σ² the mean within-pair variance less the runs' binomial share."""
    eps = 0.5 / runs
    z = logit(np.clip(np.asarray(rate, dtype=np.float64), eps, 1 - eps))
    groups = _groups(pairs)
    within = np.mean([z[g].var(ddof=1) for g in groups if len(g) > 1]) if any(len(g) > 1 for g in groups) else 0.0
    p = expit(z)
    binom = np.mean(1.0 / (runs * p * (1 - p)))  # the delta method's var of a logit rate from `runs` runs
    sigma2 = max(within - binom, 0.0)
    per_pair = np.mean([len(g) for g in groups])
    spread = np.var([z[g].mean() for g in groups], ddof=1) if len(groups) > 1 else 0.0  # one pair: none seen
    tau2 = max(spread - within / per_pair, 0.0)
    return {"mu": float(z.mean()), "tau": float(np.sqrt(tau2)), "sigma": float(np.sqrt(sigma2))}


def fit_paired_model(rate_a: np.ndarray, rate_b: np.ndarray, pairs: Sequence[str], runs: int) -> dict[str, float]:
    """The power model of two methods on the same dev units: μ, τ, σ from the first method's rates
    (:func:`fit_dev_model`), and the spread of the second's difference from it (probability scale, by
    moments): σ_e² the mean within-pair variance of the unit differences less the runs' binomial share,
    τ_e² the variance of the pair mean differences less their within-pair share; ``diff`` their mean."""
    a, b = (np.asarray(r, dtype=np.float64) for r in (rate_a, rate_b))
    d = b - a
    groups = _groups(pairs)
    multi = [g for g in groups if len(g) > 1]
    within = float(np.mean([d[g].var(ddof=1) for g in multi])) if multi else 0.0
    binom = float(np.mean((a * (1 - a) + b * (1 - b)) / max(runs - 1, 1)))  # unbiased per-unit share
    per_pair = float(np.mean([len(g) for g in groups]))
    between = float(np.var([d[g].mean() for g in groups], ddof=1)) if len(groups) > 1 else 0.0
    return {
        **fit_dev_model(a, pairs, runs),
        "tau_effect": float(np.sqrt(max(between - within / per_pair, 0.0))),
        "sigma_effect": float(np.sqrt(max(within - binom, 0.0))),
        "diff": float(d.mean()),
    }


def simulate_power(
    model: dict[str, float],
    n_pairs: int,
    draws: int,
    runs: int,
    delta: float,
    alpha: float = 0.05,
    alternative: Alternative = "greater",
    sims: int = 400,
    seed: int = 0,
) -> float:
    """The share of ``sims`` simulated studies (``n_pairs`` pairs × ``draws`` draws × ``runs`` runs per
    method) in which the sign-flip test at ``alpha`` finds the second method better (two-sided: different)."""
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(sims):
        z = model["mu"] + model["tau"] * rng.standard_normal((n_pairs, 1))
        z = z + model["sigma"] * rng.standard_normal((n_pairs, draws))
        p1 = expit(z)
        shift = delta + model.get("tau_effect", 0.0) * rng.standard_normal((n_pairs, 1))
        shift = shift + model.get("sigma_effect", 0.0) * rng.standard_normal((n_pairs, draws))
        p2 = np.clip(p1 + shift, 0.0, 1.0)
        a = rng.binomial(runs, p1) / runs
        b = rng.binomial(runs, p2) / runs
        d = (b - a).mean(axis=1)
        hits += signflip_p(d, alternative, seed=int(rng.integers(2**31))) <= alpha
    return hits / sims


def draws_for_power(
    model: dict[str, float],
    n_pairs: int,
    runs: int,
    delta: float,
    target: float = 0.8,
    alpha: float = 0.05,
    alternative: Alternative = "greater",
    max_draws: int = 64,
    sims: int = 400,
    seed: int = 0,
) -> tuple[int | None, list[tuple[int, float]]]:
    """The fewest draws (doubling, then halving the bracket) whose simulated power reaches ``target``, and
    every (draws, power) tried; None when ``max_draws`` does not."""
    tried: dict[int, float] = {}

    def power(n: int) -> float:
        if n not in tried:
            tried[n] = simulate_power(model, n_pairs, n, runs, delta, alpha, alternative, sims, seed)
        return tried[n]

    hi = 1
    while power(hi) < target:
        if hi >= max_draws:
            return None, sorted(tried.items())
        hi = min(2 * hi, max_draws)
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if power(mid) >= target else (mid, hi)
    return hi, sorted(tried.items())
