"""The study's secondary outcomes from units.csv: survival, trials to a Success, best score, pair-level."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from bakgrasp.emulate.outcomes import outcomes, read_units, survival
from bakgrasp.errors import BadData
from bakgrasp.pipeline.emulate_outcomes import run_outcomes


def _write(path, rows):
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["unit", "method", "run", "first_success", "best"])
        w.writerows(rows)
    return path


def _study(tmp_path):
    """4 pairs × 2 draws × 2 runs; top-10 succeeds at trial 1 on every run of pairs a, b and never on c, d;
    BAK succeeds at trial 3 everywhere."""
    rows = []
    for pair in ("a/t", "b/t", "c/t", "d/t"):
        for draw in (0, 1):
            for run in (0, 1):
                top = 1 if pair in ("a/t", "b/t") else 0
                rows.append([f"{draw}/{pair}", "topk", run, top, 4.0 if top else 2.0])
                rows.append([f"{draw}/{pair}", "bak", run, 3, 4.0])
    return _write(tmp_path / "units.csv", rows)


def test_survival_and_the_paired_outcomes_have_their_known_values(tmp_path):
    data = read_units(_study(tmp_path), trials=10)
    out = outcomes(data, trials=10)
    assert out["units"] == 8 and out["pairs"] == 4
    assert out["survival"]["topk"]["s"] == [0.5] * 10  # half the runs succeed at trial 1, the rest never
    assert out["survival"]["bak"]["s"] == [1.0, 1.0] + [0.0] * 8
    # trials to a Success, a run without one counted as 11: top-10 (1 + 11) / 2 = 6, BAK 3
    assert out["trials_to_success"]["topk"]["mean"] == 6.0 and out["trials_to_success"]["bak"]["mean"] == 3.0
    v = out["trials_to_success"]["bak"]["vs_topk"]
    assert v["diff"] == -3.0 and v["ci95"][0] < -3.0 < v["ci95"][1]  # pairs a, b: +2; c, d: -8
    assert out["best_score"]["bak"]["vs_topk"]["diff"] == 1.0
    # the sign-flip p of the mean -3 over the pairs' (+2, +2, -8, -8): |mean| >= 3 exactly when the two 8s
    # share a sign, 8 of the 16 patterns
    assert v["p_unadjusted"] == pytest.approx(0.5)


def test_survival_counts_a_run_until_its_first_success():
    s = survival(np.array([[1, 0], [3, 10]]), trials=10)
    assert s[0].tolist() == [0.5] * 10
    assert s[1].tolist() == [1.0, 1.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0]


def test_a_malformed_units_file_is_refused_by_name(tmp_path):
    bad = _write(tmp_path / "units.csv", [["0/a/t", "topk", 0, 12, 4.0]])  # trial 12 of 10
    with pytest.raises(BadData, match="units.csv:2"):
        read_units(bad, trials=10)
    uneven = _write(tmp_path / "u2.csv", [["0/a/t", "topk", 0, 1, 4.0], ["1/a/t", "bak", 0, 1, 4.0]])
    with pytest.raises(BadData, match="same units"):
        read_units(uneven, trials=10)
    (tmp_path / "u3.csv").write_text("a,b\n1,2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "bakgrasp.pipeline.emulate_outcomes", str(tmp_path / "u3.csv")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "u3.csv" in proc.stderr and proc.stderr.count("\n") == 1


def test_the_outcomes_are_written_beside_the_units(tmp_path):
    run_outcomes(_study(tmp_path), trials=10)
    assert (tmp_path / "outcomes.json").is_file() and (tmp_path / "survival.png").stat().st_size > 10_000
