"""What DVC compares: metrics files refuse timings; data plots' interpolated PR curve."""
import numpy as np
import pytest

from bakgrasp.io import read_json
from bakgrasp.metrics import write_metrics
from bakgrasp.plotdata import interpolated_pr


def test_metrics_files_hold_results_rounded_and_refuse_timings(tmp_path):
    p = write_metrics(tmp_path, "train", {"best_val_loss": 0.123456789, "validation": {"MAP": 0.9, "x": None}})
    assert read_json(p) == {"best_val_loss": 0.1235, "validation": {"MAP": 0.9}}
    with pytest.raises(ValueError, match="seconds"):
        write_metrics(tmp_path, "train", {"best_val_loss": 0.1, "final": {"seconds": 3.0}})


def test_interpolated_precision_is_the_best_precision_at_any_higher_recall():
    from sklearn.metrics import precision_recall_curve

    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 300)
    s = y * 0.5 + rng.random(300)
    got = interpolated_pr(y, s)
    p, r, _ = precision_recall_curve(y, s)
    for g, level in zip(got, np.linspace(0, 1, 101)):
        assert g == pytest.approx(p[r >= level - 1e-12].max())
    assert np.all(np.diff(got) <= 1e-12)
