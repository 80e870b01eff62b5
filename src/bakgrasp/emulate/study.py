"""The emulated robot experiments as a study that can decide: draws, re-placement, statistics.

**Units.**  A *draw* is one seed of the scene — the EOD instances' shapes, their hidden physics, where they
land, the camera's noise.  A *unit* is one (draw, object-task pair); each method runs ``runs`` times on a
unit, 10 trials each.  Draws come from two pre-registered, disjoint seed lists (``emulate.study``):
``dev_seeds`` for every choice (a prior, a lengthscale, an acquisition setting, a new method) and
``report_seeds``, never used for a choice; a report says which list made it.

**Re-placement** (:func:`replacement`): the paper's operator put the object back by hand between trials,
so no two executions saw quite the same scene.  Before every execution the object is moved from where it
settled by a seeded planar perturbation — (dx, dy) ~ N(0, σ_xy²) each, a turn ~ N(0, σ_yaw²) about the
vertical through its centre of mass, every component clipped at 2σ (defaults σ_xy = 3 mm, σ_yaw = 3°, so
at most 6 mm and 6°).  The perturbation of run r's trial t is the same for every method (common random
numbers: methods are compared on the same placements) and the robot does not re-perceive it.

**Statistics** (:func:`study_summary`; ``scipy.stats`` for the tests, ``statsmodels`` for Holm and power):

* per method: ``success`` — the fraction of unit-runs with a Success within the trials, its 95 %
  percentile-bootstrap interval over *units* (a unit's runs share a scene: they are not independent);
  ``trials_to_success`` — mean trial of the first Success over runs that have one, and ``censored`` the
  mean with failed runs counted as ``trials + 1``;
* paired comparisons vs ``topk`` and vs ``random`` on per-unit success rates: the mean difference, its
  unit-bootstrap interval and a Wilcoxon signed-rank p (zero differences dropped; p = 1 when all are
  zero), Holm-adjusted across the methods of one comparison;
* ``topk_fails``: the same on the units where top-10 never succeeds — selected on top-10's outcome, so
  descriptive only (no p);
* ``pair_level``: the same per method and comparisons with the units clustered by their object–task pair
  (:mod:`.clustered`: the two-stage bootstrap over pairs, then units; the pair-level sign-flip test);
* ``power``: per comparison the smallest difference in success rate the design detects with 80 % power at
  α = 0.05 (two-sided, paired normal approximation): (z₀.₉₇₅ + z₀.₈) · sd(d) / √units.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from scipy import stats

from .cell import SUCCESS
from .clustered import holm, pair_level, primary_test


def replacement(seed: int, unit: str, run: int, trial: int, xy: float, yaw_deg: float) -> tuple[float, float, float]:
    """(dx, dy, dyaw in radians) of one execution's re-placement (module docstring): seeded by (draw seed,
    unit name, run, trial), each component N(0, σ²) clipped at 2σ."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), *map(ord, unit), int(run), int(trial), 7]))
    z = np.clip(rng.standard_normal(3), -2.0, 2.0)
    return float(z[0] * xy), float(z[1] * xy), float(np.deg2rad(z[2] * yaw_deg))


def first_success(scores: Sequence[float]) -> int:
    """The 1-based trial of the first Success in one run's scores, 0 if none."""
    for i, s in enumerate(scores):
        if s >= SUCCESS:
            return i + 1
    return 0


def first_successes(results: dict[str, dict], methods: Sequence[str]) -> dict[str, np.ndarray]:
    """Per method (``topk`` included) the first-success trial of every run of every unit, [units, runs]."""
    return {
        m: np.asarray(
            [[first_success(run) for run in (r["topk"] if m == "topk" else r["bo"][m])] for r in results.values()]
        )
        for m in methods
    }


def wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of paired differences (zeros dropped); 1 when all are zero."""
    d = np.asarray(d, dtype=np.float64)
    if not np.any(d != 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def _boot_mean(x: np.ndarray, idx: np.ndarray) -> list[float]:
    m = x[idx].mean(axis=1)
    return [round(float(v), 4) for v in np.quantile(m, [0.025, 0.975])]


def mdd(d: np.ndarray, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest mean paired difference detectable with ``power`` at two-sided ``alpha`` by the paired
    z-test: statsmodels' standardised effect size for one sample of n differences, times sd(d)
    (≈ (z_{1−α/2} + z_power) · sd(d) / √n)."""
    # lazy: statsmodels takes ~1.3 s to import; only the study's statistics need it
    from statsmodels.stats.power import NormalIndPower

    n = len(d)
    if n < 2:
        return float("nan")
    sd = float(np.std(d, ddof=1))
    effect = NormalIndPower().solve_power(nobs1=n, alpha=alpha, power=power, ratio=0, alternative="two-sided")
    return float(effect * sd)


def study_summary(
    first: dict[str, np.ndarray],
    trials: int,
    seed: int,
    resamples: int = 4000,
    pairs: Sequence[str] | None = None,
    primary: Any = None,
) -> dict[str, Any]:
    """The study's statistics (module docstring) from ``first``: per method the first-success trial of
    every run of every unit, [units, runs] (0: none; top-10 included as ``topk``); with each unit's
    object–task pair ``pairs``, also the pair-level ones (:func:`.clustered.pair_level`) and, given the
    declared ``primary`` hypothesis (``emulate.study.primary``), its test (:func:`.clustered.primary_test`)."""
    methods = list(first)
    units = len(next(iter(first.values()))) if first else 0
    ok = {m: (np.asarray(v) > 0) for m, v in first.items()}
    rate = {m: v.mean(axis=1) for m, v in ok.items()}  # per unit
    idx = np.random.default_rng(seed).integers(0, max(units, 1), size=(resamples, max(units, 1)))
    out: dict[str, Any] = {"units": units, "methods": {}, "power": {}}
    for m in methods:
        f = np.asarray(first[m])
        hit = f[f > 0]
        out["methods"][m] = {
            "success": round(float(ok[m].mean()), 4) if units else float("nan"),
            "success_ci95": _boot_mean(rate[m], idx) if units > 1 else None,
            "runs": int(f.size),
            "trials_to_success": round(float(hit.mean()), 3) if len(hit) else None,
            "censored_trials_to_success": round(float(np.where(f > 0, f, trials + 1).mean()), 3) if f.size else None,
        }
    for ref in ("topk", "random"):
        if ref not in rate:
            continue
        others = [m for m in methods if m != ref and not (ref == "random" and m == "topk")]
        ps = []
        for m in others:
            d = rate[m] - rate[ref]
            ps.append(wilcoxon_p(d))
            out["methods"][m][f"vs_{ref}"] = {
                "diff": round(float(d.mean()), 4),
                "ci95": _boot_mean(d, idx) if units > 1 else None,
            }
            v = mdd(d)
            out["power"][f"{m}_vs_{ref}"] = round(v, 4) if np.isfinite(v) else None
        for m, p_raw, p_adj in zip(others, ps, holm(ps) if ps else []):
            out["methods"][m][f"vs_{ref}"].update(p=round(p_adj, 5), p_unadjusted=round(p_raw, 5))
    if "topk" in rate:
        fails = np.flatnonzero(rate["topk"] == 0)
        sub: dict[str, Any] = {"units": int(len(fails)), "note": "selected on top-10's outcome: descriptive"}
        if len(fails):
            jdx = np.random.default_rng(seed + 1).integers(0, len(fails), size=(resamples, len(fails)))
            for m in methods:
                r = rate[m][fails]
                sub[m] = {
                    "success": round(float(ok[m][fails].mean()), 4),
                    "success_ci95": _boot_mean(r, jdx) if len(fails) > 1 else None,
                }
        out["topk_fails"] = sub
    if pairs is not None and units > 1:
        key = (primary.method, primary.versus) if primary is not None else None
        out["pair_level"] = pair_level(rate, pairs, seed, primary=key)
        if primary is not None and primary.method in rate and primary.versus in rate:
            out["primary"] = primary_test(
                rate, pairs, primary.method, primary.versus, primary.alternative, primary.alpha, seed
            )
    vals = [v for v in out["power"].values() if v is not None]
    out["power"]["detectable_at_80"] = round(max(vals), 4) if vals else None
    out["power"]["note"] = (
        "smallest mean difference in per-unit success rate detected with 80 % power at "
        "alpha = 0.05, two-sided, paired normal approximation; detectable_at_80: the largest"
    )
    return out
