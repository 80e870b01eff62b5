"""The emulation study's statistics on constructed outcomes with known answers; re-placement noise."""

import numpy as np
import pytest

from bakgrasp.emulate.study import first_success, holm, mdd, replacement, study_summary, wilcoxon_p


def test_holm_on_a_worked_example():
    # sorted 0.01, 0.03, 0.04 → ×3, ×2, ×1 = 0.03, 0.06, 0.04 → monotone 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])


def test_first_success_and_wilcoxon_edge_cases():
    assert first_success([1, 2, 4, 4]) == 3 and first_success([1, 3]) == 0
    assert wilcoxon_p(np.zeros(8)) == 1.0
    # 12 units all +1: the exact two-sided signed-rank p is 2 / 2^12
    assert wilcoxon_p(np.ones(12)) == pytest.approx(2 / 4096)


def test_a_method_that_always_wins_and_one_that_never_differs():
    units, runs = 12, 3
    topk = np.zeros((units, runs), int)  # never succeeds
    first = {"topk": topk, "random": np.full((units, runs), 5), "win": np.full((units, runs), 2), "same": topk.copy()}
    s = study_summary(first, trials=10, seed=0, resamples=500)
    win, same = s["methods"]["win"], s["methods"]["same"]
    assert win["success"] == 1.0 and win["success_ci95"] == [1.0, 1.0] and win["trials_to_success"] == 2.0
    assert win["vs_topk"]["diff"] == 1.0 and win["vs_topk"]["ci95"] == [1.0, 1.0]
    # Holm over the three methods compared with top-10: raw p 2/4096 for random and win, 1 for same
    assert win["vs_topk"]["p_unadjusted"] == pytest.approx(2 / 4096, abs=1e-5)
    assert win["vs_topk"]["p"] == pytest.approx(3 * 2 / 4096, abs=1e-5)
    assert same["vs_topk"] == {"diff": 0.0, "ci95": [0.0, 0.0], "p": 1.0, "p_unadjusted": 1.0}
    assert same["censored_trials_to_success"] == 11.0 and same["trials_to_success"] is None
    assert win["vs_random"]["diff"] == 0.0 and win["vs_random"]["p"] == 1.0
    assert s["topk_fails"]["units"] == 12 and s["topk_fails"]["win"]["success"] == 1.0
    assert s["power"]["same_vs_topk"] == 0.0  # no spread: any difference would show


def test_power_is_the_paired_normal_approximation():
    d = np.array([0.5, -0.5] * 8)  # sd 0.5164, n 16
    assert mdd(d) == pytest.approx((1.959964 + 0.841621) * np.std(d, ddof=1) / 4, rel=1e-5)


def test_replacement_is_seeded_bounded_and_shared_by_methods():
    a = replacement(3, "mug/pour", 1, 4, 0.003, 3.0)
    assert a == replacement(3, "mug/pour", 1, 4, 0.003, 3.0)  # the same slot: the same placement (any method)
    assert a != replacement(3, "mug/pour", 1, 5, 0.003, 3.0) != replacement(4, "mug/pour", 1, 4, 0.003, 3.0)
    z = np.array([replacement(0, "knife/cut", r, t, 0.003, 3.0) for r in range(20) for t in range(50)])
    assert np.abs(z[:, :2]).max() <= 0.006 + 1e-12 and np.abs(z[:, 2]).max() <= np.deg2rad(6.0) + 1e-12
    assert 0.0025 < z[:, 0].std() < 0.0032 and abs(z[:, 0].mean()) < 3e-4  # σ = 3 mm, clipped at 2σ
    assert replacement(0, "knife/cut", 0, 0, 0.0, 0.0) == (0.0, 0.0, 0.0)
