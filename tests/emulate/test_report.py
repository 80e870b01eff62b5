"""The emulate report's outcome-by-standoff table on constructed execution logs."""

from bakgrasp.emulate.report import by_standoff, by_standoff_by_object


def _e(d, score):
    return {"grasp": [0, 0, 0, 0, 0, 1, 0, d], "palm_offset": 0.0, "score": score, "reason": ""}


def test_outcomes_by_standoff_bins_only_executed_grasps():
    results = {
        "a/t": {
            "log": [_e(0.0, 4.0), _e(0.005, 1.0), _e(0.012, 2.0), _e(0.03, 2.0), _e(0.029, 4.0), _e(0.02, 0.5)]
        },  # the No-plan one is not an executed grasp
        "b/t": {"log": [_e(0.025, 3.0)]},
        "c/t": {},
    }
    rows = by_standoff(results, 0.03)
    assert [r["executed"] for r in rows] == [2, 1, 3]
    assert rows[0]["success"] == 0.5 and rows[0]["no_lift"] == 0.5
    assert rows[1]["lift_failed"] == 1.0
    assert abs(rows[2]["lift_failed"] - 1 / 3) < 1e-12 and abs(rows[2]["wrong_grasp"] - 1 / 3) < 1e-12
    assert rows[2]["d_cm"] == [2.0, 3.0]


def test_grown_standoffs_get_their_own_bin():
    """Grasps stopped above the table have standoffs beyond the requested range: a 3–4 cm bin appears."""
    results = {"a/t": {"log": [_e(0.0, 4.0), _e(0.034, 1.0), _e(0.0399, 4.0)]}}
    rows = by_standoff(results, 0.03)
    assert [r["d_cm"] for r in rows] == [[0.0, 1.0], [1.0, 2.0], [2.0, 3.0], [3.0, 4.0]]
    assert [r["executed"] for r in rows] == [1, 0, 0, 2] and rows[3]["success"] == 0.5


def test_per_pair_table_counts_runs_with_a_success():
    from bakgrasp.emulate.report import per_pair_table

    results = {
        "0/mug/pour": {
            "topk": [[1.0, 2.0, 4.0], [1.0, 1.0, 1.0]],
            "bo": {"se": [[1, 4, 4], [1, 1, 2]], "bak": [[4, 4, 4], [1, 4, 4]]},
        },
        "0/pen/handover": {
            "topk": [[1.0, 0.5], [1.0]],
            "bo": {"se": [[1, 1, 1], [1, 1, 3]], "bak": [[1, 1, 1], [2, 2, 2]]},
        },
    }
    rows = per_pair_table(results, ["se", "bak"])
    assert rows[0] == "| draw | object | task | top-10 | se | bak |"
    assert rows[2] == "| 0 | mug | pour | 1/2 | 1/2 | 2/2 |"
    assert rows[3] == "| 0 | pen | handover | 0/2 | 0/2 | 0/2 |"


def test_success_intervals_resample_pairs():
    """Pair-level bootstrap: a method that succeeds on every run of every pair has the interval [1, 1];
    top-10 succeeding on half the pairs has an interval around 0.5 that excludes neither 0.5 nor both ends;
    the difference is taken on the same resampled pairs, so 'always' minus top-10 stays in [0, 1]."""
    from bakgrasp.emulate.report import success_intervals

    results = {
        f"0/o{i}/t": {"topk": [[4.0]] if i % 2 else [[1.0]], "bo": {"bak": [[1, 4], [4, 4]], "se": [[1, 1], [1, 1]]}}
        for i in range(20)
    }
    ci, diff = success_intervals(results, ["bak", "se"], seed=0)
    assert ci["bak"] == [1.0, 1.0] and ci["se"] == [0.0, 0.0]
    assert 0.2 < ci["topk"][0] < 0.5 < ci["topk"][1] < 0.8
    assert 0.2 < diff["bak"][0] <= diff["bak"][1] < 0.8
    assert diff["se"] == [-ci["topk"][1], -ci["topk"][0]]
    assert success_intervals(results, ["bak", "se"], seed=0) == (ci, diff)


def test_bo_locality_measures_distance_to_the_incumbent():
    """Trial 4 sits on the incumbent (trial 2), trial 5 is 10 cm from it (trial 4 ties trial 2, which stays
    the incumbent); trial 6 follows a Success and is not searching any more."""
    from bakgrasp.emulate.report import bo_locality

    def g(x):
        return [x, 0, 0, 0, 0, 1, 0, 0.01]

    tr = {
        "kernel": ["init"] * 3 + ["se"] * 3,
        "candidate": [0] * 6,
        "grasp": [g(0.0), g(0.05), g(0.2), g(0.05), g(0.15), g(0.3)],
        "score": [1.0, 2.0, 1.0, 2.0, 4.0, 1.0],
    }
    loc = bo_locality({"a/t": {"bo_trace": {"se": [tr]}}, "b/t": {}}, n_init=3)
    assert set(loc) == {"se"} and loc["se"]["trials"] == 2  # trial 6 comes after the Success: not counted
    assert loc["se"]["within"] == 0.5 and abs(loc["se"]["mean_cm"] - 5.0) < 1e-9


def test_bo_curves_are_drawn_again_from_the_committed_json(tmp_path):
    """The BO-vs-top-10 figure needs only ``emulate.json``: ``scripts/redraw.py emulate`` makes it; the
    differences it draws are per unit, top-10's runs shorter than k keeping their best."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    import numpy as np

    from bakgrasp.emulate.report import _unit_curves

    summary = {
        "bo": {
            "0/mug/pour": {"se": [1.0, 4.0], "bak": [1.0, 2.0]},
            "0/pan/support": {"se": [2.0, 2.0], "bak": [3.0, 4.0]},
        },
        "topk": {"0/mug/pour": [[1.0, 2.0], [2.0]], "0/pan/support": [[0.5, 3.0], [4.0, 1.0]]},
        "mean_best": {"se": [1.5, 3.0], "bak": [2.0, 3.0]},
        "success_rate": {"topk": 0.5, "se": 0.5, "bak": 0.5},
        "runs": 2,
        "trials": 2,
    }
    units, top, bo = _unit_curves(summary, 2)
    assert units == ["0/mug/pour", "0/pan/support"]
    assert np.allclose(top, [[1.5, 2.0], [2.25, 3.5]])
    assert np.allclose(bo["bak"] - top, [[-0.5, 0.0], [0.75, 0.5]])
    (tmp_path / "emulate.json").write_text(json.dumps(summary))
    root = Path(__file__).resolve().parents[2]
    subprocess.run(
        [sys.executable, "scripts/redraw.py", "emulate", str(tmp_path), "1"], cwd=root, check=True, capture_output=True
    )
    assert (tmp_path / "bo_curves.png").stat().st_size > 5000


def test_standoff_by_object_shares_the_bins_of_all_pairs():
    """Per object on the pooled bins: an object that is only executed at small standoffs keeps empty far bins,
    and the per-object counts add up to the pooled table's."""
    results = {
        "0/pan/handover": {"object": "pan", "log": [_e(0.002, 2.0), _e(0.004, 2.0), _e(0.006, 4.0)]},
        "0/pen/write": {"object": "pen", "log": [_e(0.025, 4.0), _e(0.035, 2.0)]},
        "1/pen/write": {"object": "pen", "log": [_e(0.021, 3.0)]},
    }
    pooled = by_standoff(results, 0.03)
    per = by_standoff_by_object(results, pooled)
    assert sorted(per) == ["pan", "pen"]
    assert all([r["d_cm"] for r in rows] == [r["d_cm"] for r in pooled] for rows in per.values())
    assert [r["executed"] for r in per["pan"]] == [3, 0, 0, 0]
    assert [r["executed"] for r in per["pen"]] == [0, 0, 2, 1]
    assert abs(per["pan"][0]["lift_failed"] - 2 / 3) < 1e-12 and per["pen"][2]["success"] == 0.5
    assert [sum(rows[b]["executed"] for rows in per.values()) for b in range(4)] == [r["executed"] for r in pooled]


def test_the_curves_band_resamples_pairs():
    """The figure's band is the study's pair-clustered bootstrap: two pairs whose units agree within the pair
    (1 and 3) give the mean 2 and the band [1, 3] (both pairs drawn the same); equal units, a zero-width band."""
    import numpy as np

    from bakgrasp.emulate.report import clustered_band

    a = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, 2.0], [3.0, 2.0]])
    mean, lo, hi = clustered_band(a, ["mug/pour", "mug/pour", "pan/support", "pan/support"])
    assert np.allclose(mean, [2.0, 2.0]) and np.allclose(lo, [1.0, 2.0]) and np.allclose(hi, [3.0, 2.0])
