"""Best-so-far curves of BO runs: their statistics (mean and Student-t interval over runs), the paper's
figure (mean best cost per trial with 95 % bands), long-format CSV rows for ``dvc plots``, the summary row."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ..plotting import pyplot, save_png
from .functions import NAMES, PHI_VARIANTS


def mean_ci(costs: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Mean over runs (axis 0) and the half-width of its Student-t confidence interval."""
    n = costs.shape[0]
    mean = costs.mean(0)
    if n < 2:
        return mean, np.zeros_like(mean)
    half = stats.t.ppf(0.5 + level / 2, n - 1) * costs.std(0, ddof=1) / np.sqrt(n)
    return mean, half


def summary_row(curve: np.ndarray) -> dict[str, Any]:
    mean, half = mean_ci(curve)
    return {"final_mean": float(mean[-1]), "ci95": float(half[-1]), "runs": int(curve.shape[0]),
            "trials": int(curve.shape[1])}


def plot_curves(curves: dict[str, np.ndarray], title: str, out: Path, ax=None) -> None:
    plt = pyplot()

    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(5.2, 3.8), dpi=120)
    colours = {"random": "0.45", "se": "tab:blue", "phi": "tab:orange", "sum": "tab:green", "bak": "tab:red",
               "pibo": "tab:purple", "bak_pibo": "tab:brown"}
    labels = {"random": "random", "se": "SE", "phi": r"$k_\phi$", "sum": r"$k_{sum}$", "bak": "BAK", "pibo": r"$\pi$BO",
              "bak_pibo": r"BAK+$\pi$BO"}
    for m, c in curves.items():
        mean, half = mean_ci(c)
        t = np.arange(1, len(mean) + 1)
        ax.plot(t, mean, color=colours.get(m), label=labels.get(m, m), lw=1.6)
        # a cost above its optimum cannot be negative: the t-interval's lower end is clipped at 0
        ax.fill_between(t, np.maximum(mean - half, 0.0), mean + half, color=colours.get(m), alpha=0.18, lw=0)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("trial")
    ax.set_ylabel("best cost so far (95 % t-band, clipped at 0)", fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    if own:
        fig.tight_layout()
        save_png(fig, out)


def curve_rows(curves: dict[str, np.ndarray], **extra: Any) -> list[dict[str, Any]]:
    rows = []
    for m, c in curves.items():
        mean, half = mean_ci(c)
        for t in range(len(mean)):
            rows.append({**extra, "method": m, "trial": t + 1, "mean": round(float(mean[t]), 6),
                         "lo": round(float(max(mean[t] - half[t], 0.0)), 6), "hi": round(float(mean[t] + half[t]), 6)})
    return rows


def plot_study(panels: dict, out: Path, runs: int) -> None:
    plt = pyplot()

    benches = sorted({b for b, _ in panels}, key=list(NAMES).index)
    variants = [v for v in PHI_VARIANTS if any(vv == v for _, vv in panels)]
    fig, axes = plt.subplots(len(benches), len(variants), figsize=(3.6 * len(variants), 3.0 * len(benches)),
                             dpi=110, squeeze=False)
    for i, b in enumerate(benches):
        for j, v in enumerate(variants):
            if (b, v) in panels:
                plot_curves(panels[(b, v)], f"{b}, φ {v} ({runs} runs)", out, ax=axes[i, j])
    fig.tight_layout()
    save_png(fig, out)
