"""Data plots for ``dvc plots show/diff`` (``reports/plots/*.csv``, ``reports/bo/plots/*.csv``): one file per curve
family, wide format —
an x column and one column per line — so DVC's templates draw a line per method or task and ``dvc plots
diff`` overlays two experiments' curves.  The PNG figures beside them are for reading; these are for comparing.

* ``reports/bo/plots/<benchmark>.csv`` (inside the bo_bench stage's folder, since the benchmark list is a
  parameter): trial, then per method the mean best-so-far regret over the runs;
* ``pr.csv``: recall on a fixed grid (0, 0.01, …, 1), then per task and ``overall`` the interpolated
  precision max_{r' ≥ r} P(r') (sklearn's ``precision_recall_curve``; the grid keeps the file small and
  makes two experiments' curves share x);

The train stage's per-epoch losses are dvclive's (``reports/train_live/plots/metrics/*.tsv``,
:func:`bakgrasp.pipeline.train.epoch_plots`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from .. import catalog
from ..bo.kernels import METHODS
from ..io import write_csv
from ..learn.evaluate import RECALL_GRID, interpolated_pr


def folder(reports: str | Path) -> Path:
    return Path(reports) / "plots"


def write_bo(bo_reports: str | Path, bench: str, curves: Mapping[str, np.ndarray]) -> Path:
    """``<bo reports>/plots/<bench>.csv`` from per-method [runs, trials] best-so-far regret arrays."""
    means = {m: np.asarray(c, dtype=float).mean(axis=0) for m, c in curves.items()}
    trials = len(next(iter(means.values())))
    # every method a column (empty where not run): dvc.yaml names them all, and DVC refuses a missing field
    cols = [*METHODS, *(m for m in means if m not in METHODS)]
    rows = [
        {"trial": t + 1, **{m: round(float(means[m][t]), 6) if m in means else "" for m in cols}} for t in range(trials)
    ]
    path = Path(bo_reports) / "plots" / f"{bench}.csv"
    write_csv(path, rows)
    return path


def write_pr(reports: str | Path, curves: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> Path:
    """``pr.csv``: per task (and pooled ``overall``) the interpolated precision on the recall grid."""
    cols: dict[str, np.ndarray] = {}
    for name, (y, s) in curves.items():
        if y.min() != y.max():
            cols[name] = interpolated_pr(y, s)
    if curves:
        y = np.concatenate([c[0] for c in curves.values()])
        s = np.concatenate([c[1] for c in curves.values()])
        if y.min() != y.max():
            cols["overall"] = interpolated_pr(y, s)
    names = [*catalog.TASKS, "overall"]  # every task a column (empty when absent from the test set), as above
    rows = [
        {"recall": round(float(r), 2), **{k: round(float(cols[k][i]), 6) if k in cols else "" for k in names}}
        for i, r in enumerate(RECALL_GRID)
    ]
    path = folder(reports) / "pr.csv"
    write_csv(path, rows)
    return path
