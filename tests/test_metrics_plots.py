"""What DVC compares: metrics files refuse timings; data plots' interpolated PR curve."""

import numpy as np
import pytest

from bakgrasp.io import read_json
from bakgrasp.learn.evaluate import interpolated_pr
from bakgrasp.pipeline.metrics import write_metrics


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


def _dvc_plot_specs(tmp_path, names):
    """The project's dvc.yaml plots and templates in a fresh DVC folder with one experiment's data: the Vega-Lite
    specs ``dvc plots show --json`` fills for ``names``."""
    import json
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from bakgrasp import catalog
    from bakgrasp.pipeline.plotdata import write_bo, write_pr

    root = Path(__file__).resolve().parents[1]
    shutil.copy(root / "dvc.yaml", tmp_path / "dvc.yaml")
    dvc = str(Path(sys.executable).with_name("dvc"))
    env = {**os.environ, "DVC_NO_ANALYTICS": "1"}
    subprocess.run([dvc, "init", "--no-scm", "-q"], cwd=tmp_path, check=True, env=env)
    shutil.copytree(root / ".dvc" / "plots", tmp_path / ".dvc" / "plots")
    rng = np.random.default_rng(0)
    curves = {
        m: np.minimum.accumulate(rng.random((3, 20)) * (i + 1), axis=1)
        for i, m in enumerate(["random", "se", "phi", "sum", "bak", "pibo", "bak_pibo"])
    }
    write_bo(tmp_path / "reports" / "bo", "ackley2d", curves)
    y = rng.integers(0, 2, 200)
    write_pr(tmp_path / "reports", {t: (y, y * 0.4 + rng.random(200)) for t in catalog.TASKS})
    out = subprocess.run(
        [dvc, "plots", "show", "--json", *names], cwd=tmp_path, capture_output=True, text=True, env=env, check=True
    )
    return {n: json.loads(out.stdout)["data"][n][0]["content"] for n in names}


def test_dvc_plots_give_every_method_and_task_its_own_colour(tmp_path):
    """Rendered for real (vl-convert, Vega-Lite's own renderer): the BO plot draws its seven methods in seven
    colours and the PR plot its six tasks and the pooled curve in one colour each."""
    import re

    import vl_convert as vlc

    specs = _dvc_plot_specs(tmp_path, ["bo_ackley2d", "pr_curves"])
    for name, lines in (("bo_ackley2d", 7), ("pr_curves", 7)):
        spec = specs[name]
        assert spec["encoding"]["color"]["field"] == "field", name
        svg = vlc.vegalite_to_svg(spec)
        paths = re.findall(r'<path[^>]*aria-roledescription="line mark"[^>]*stroke="(#[0-9a-fA-F]{6})"', svg)
        assert len(paths) == lines and len(set(paths)) == lines, (name, paths)
