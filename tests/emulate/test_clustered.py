"""Pair-level statistics of the emulation study on constructed outcomes with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import expit

from bakgrasp.emulate.clustered import (
    cluster_bootstrap,
    draws_for_power,
    fit_dev_model,
    fit_paired_model,
    pair_level,
    pair_means,
    primary_test,
    signflip_p,
    simulate_power,
)


def test_the_sign_flip_p_is_the_exact_share_of_sign_patterns():
    assert signflip_p(np.ones(16), "greater") == 1 / 2**16  # only the observed pattern is as large
    assert signflip_p(np.ones(16)) == 2 / 2**16  # and its mirror, two-sided
    assert signflip_p(np.array([1.0, -1.0] * 8)) == 1.0
    assert signflip_p(np.zeros(5)) == 1.0
    # d = (3, 1, 2): the 8 patterns' means are ±2, ±0, ±4/3, ±2/3 … only (+,+,+) reaches 2
    assert signflip_p(np.array([3.0, 1.0, 2.0]), "greater") == 1 / 8
    # d = (3, 1, −1), mean 1: the sums 3 + 1 − 1, 3 + 1 + 1 and 3 − 1 + 1 reach 3; the other five do not
    assert signflip_p(np.array([3.0, 1.0, -1.0]), "greater") == 3 / 8


def test_a_sampled_sign_flip_agrees_with_the_exact_one():
    d = np.random.default_rng(1).normal(0.1, 1.0, 16)
    exact = signflip_p(d, "greater")
    sampled = signflip_p(d, "greater", exact_max=8)
    assert abs(exact - sampled) < 0.01


def test_the_cluster_bootstrap_sees_the_pairs_not_the_units():
    """8 pairs of 10 units, every unit of a pair alike (4 pairs always succeed, 4 never): the interval is
    that of 8 pair means — Binomial(8, ½)/8's 2.5 % and 97.5 % points, 1/8…2/8 and 6/8…7/8 — not the
    narrow one 80 independent units would give."""
    pairs = [f"p{j}" for j in range(8) for _ in range(10)]
    x = np.array([float(j % 2) for j in range(8) for _ in range(10)])
    mean, (lo, hi) = cluster_bootstrap(x, pairs, resamples=4000, seed=3)
    assert mean == 0.5
    assert 0.125 <= lo <= 0.25 and 0.75 <= hi <= 0.875
    np.testing.assert_array_equal(pair_means(x, pairs), [0, 1, 0, 1, 0, 1, 0, 1])
    rng = np.random.default_rng(3)
    naive = np.quantile(x[rng.integers(0, 80, size=(4000, 80))].mean(axis=1), [0.025, 0.975])
    assert hi - lo > 2 * (naive[1] - naive[0])


def _simulate(model, n_pairs, draws, runs, seed):
    rng = np.random.default_rng(seed)
    z = (
        model["mu"]
        + model["tau"] * rng.standard_normal((n_pairs, 1))
        + model["sigma"] * rng.standard_normal((n_pairs, draws))
    )
    rate = rng.binomial(runs, expit(z)) / runs
    return rate.ravel(), [f"p{j}" for j in range(n_pairs) for _ in range(draws)]


def test_the_dev_model_recovers_known_parameters():
    want = {"mu": 0.3, "tau": 1.0, "sigma": 0.5}
    rate, pairs = _simulate(want, n_pairs=300, draws=20, runs=400, seed=2)
    got = fit_dev_model(rate, pairs, runs=400)
    for k, v in want.items():
        assert got[k] == pytest.approx(v, abs=0.12), k


def test_the_paired_model_recovers_the_effects_spread():
    """Two methods on shared scenes, the second's probability the first's + 0.1 + a pair effect (sd 0.08)
    + a draw effect (sd 0.05): the moments recover both spreads and the mean difference."""
    rng = np.random.default_rng(5)
    n_pairs, draws, runs = 400, 12, 50
    z = 0.2 + 0.5 * rng.standard_normal((n_pairs, 1)) + 0.3 * rng.standard_normal((n_pairs, draws))
    p1 = expit(z)
    shift = 0.1 + 0.08 * rng.standard_normal((n_pairs, 1)) + 0.05 * rng.standard_normal((n_pairs, draws))
    p2 = np.clip(p1 + shift, 0, 1)
    a, b = rng.binomial(runs, p1) / runs, rng.binomial(runs, p2) / runs
    pairs = [f"p{j}" for j in range(n_pairs) for _ in range(draws)]
    got = fit_paired_model(a.ravel(), b.ravel(), pairs, runs)
    assert got["diff"] == pytest.approx(0.1, abs=0.01)
    assert got["tau_effect"] == pytest.approx(0.08, abs=0.015)
    assert got["sigma_effect"] == pytest.approx(0.05, abs=0.015)


def test_a_pair_varying_effect_costs_power():
    base = {"mu": 0.0, "tau": 0.8, "sigma": 0.6}
    even = simulate_power(base, 16, 8, 5, delta=0.08, alternative="two-sided", sims=200, seed=3)
    varied = simulate_power(
        {**base, "tau_effect": 0.15}, 16, 8, 5, delta=0.08, alternative="two-sided", sims=200, seed=3
    )
    assert varied < even - 0.1
    null = simulate_power({**base, "tau_effect": 0.15}, 16, 8, 5, delta=0.0, alternative="two-sided", sims=300)
    assert null <= 0.05 + 0.04  # a symmetric spread about 0 keeps the level


def test_simulated_power_holds_its_level_and_grows_with_the_effect_and_the_draws():
    model = {"mu": 0.0, "tau": 0.8, "sigma": 0.6}
    assert simulate_power(model, 16, 4, 5, delta=0.0, sims=400, seed=1) <= 0.05 + 0.035  # type-I error ≈ α
    small = simulate_power(model, 16, 2, 5, delta=0.08, sims=200, seed=1)
    large = simulate_power(model, 16, 24, 5, delta=0.08, sims=200, seed=1)
    assert small < large
    assert simulate_power(model, 16, 4, 5, delta=0.4, sims=100, seed=1) >= 0.95
    n, tried = draws_for_power(model, 16, 5, delta=0.15, sims=100, seed=4, max_draws=32)
    power = dict(tried)
    assert n is not None and power[n] >= 0.8 and all(p < 0.8 for k, p in power.items() if k < n)


def test_the_pair_level_summary_judges_pairs_and_adjusts_for_the_family():
    """4 pairs × 3 draws: BO succeeds where top-10 fails on every unit of every pair — a difference of 1 in
    each pair, so the sign-flip p is 2/16 (the observed pattern and its mirror) before Holm; a method equal to
    top-10 everywhere has p = 1.  Through ``study_summary`` with each unit's pair."""
    from bakgrasp.emulate.study import study_summary

    pairs = [f"p{j}" for j in range(4) for _ in range(3)]
    first = {
        "topk": np.zeros((12, 2), dtype=int),
        "bak": np.full((12, 2), 3),
        "se": np.zeros((12, 2), dtype=int),
        "random": np.zeros((12, 2), dtype=int),
    }
    s = study_summary(first, trials=10, seed=0, pairs=pairs)["pair_level"]
    assert s["pairs"] == 4
    bak = s["methods"]["bak"]
    assert bak["success"] == 1.0 and bak["vs_topk"]["diff"] == 1.0 and bak["vs_topk"]["ci95"] == [1.0, 1.0]
    assert bak["vs_topk"]["p_unadjusted"] == 2 / 16
    assert bak["vs_topk"]["p"] == min(1.0, 3 * 2 / 16)  # Holm over bak, se, random: the smallest p times 3
    assert s["methods"]["se"]["vs_topk"]["p"] == 1.0


def test_the_primary_test_is_unadjusted_and_left_out_of_the_secondary_family():
    """bak beats topk in every one of 8 pairs: the primary's two-sided sign-flip p is 2/2^8 (the two
    all-one-sign patterns), unadjusted; the secondary Holm family vs topk holds the other methods only."""
    pairs = [f"p{j}" for j in range(8) for _ in range(3)]
    rate = {
        "topk": np.full(24, 0.2),
        "bak": np.full(24, 0.6),
        "se": np.full(24, 0.2) + np.tile([0.1, -0.1, 0.0], 8),
        "random": np.full(24, 0.2),
    }
    out = primary_test(rate, pairs, "bak", "topk", "two-sided", 0.05, seed=0)
    assert out["p"] == pytest.approx(2 / 2**8, abs=1e-5) and out["diff"] == pytest.approx(0.4)
    assert out["verdict"] == "bak better than topk" and out["pairs"] == 8
    one = primary_test(rate, pairs, "bak", "topk", "greater", 0.05, seed=0)
    assert one["p"] == pytest.approx(1 / 2**8, abs=1e-5)
    pl = pair_level(rate, pairs, 0, primary=("bak", "topk"))
    assert pl["methods"]["bak"]["vs_topk"]["primary"] and "p" not in pl["methods"]["bak"]["vs_topk"]
    assert pl["methods"]["se"]["vs_topk"]["p"] == pl["methods"]["se"]["vs_topk"]["p_unadjusted"] == 1.0
    worse = primary_test({"topk": rate["bak"], "bak": rate["topk"]}, pairs, "bak", "topk", "two-sided", 0.05, 0)
    assert worse["verdict"] == "bak worse than topk"
    flat = primary_test({"topk": rate["topk"], "bak": rate["topk"]}, pairs, "bak", "topk", "two-sided", 0.05, 0)
    assert flat["p"] == 1.0 and flat["verdict"].startswith("no difference")
