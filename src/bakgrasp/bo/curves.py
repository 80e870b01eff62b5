"""Best-so-far curves of BO runs: their statistics (mean and Student-t interval over runs), the paper's
figure (mean best cost per trial with 95 % bands), long-format CSV rows for ``dvc plots``, the summary row."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ..plotting import pyplot, save_png
from ..schema import ENGINES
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
    return {
        "final_mean": float(mean[-1]),
        "ci95": float(half[-1]),
        "runs": int(curve.shape[0]),
        "trials": int(curve.shape[1]),
    }


# every method its own colour and dash: curves that coincide (k_sum on SE, say) stay visible
STYLE = {
    "random": ("0.45", (0, (1, 1.5))),
    "se": ("tab:blue", "-"),
    "phi": ("tab:orange", (0, (5, 2))),
    "sum": ("tab:green", (0, (6, 2, 1.5, 2))),
    "bak": ("tab:red", "-"),
    "pibo": ("tab:purple", (0, (2, 1.2))),
    "bak_pibo": ("tab:brown", (0, (8, 2, 1.5, 2, 1.5, 2))),
}
LABEL = {
    "random": "random",
    "se": "SE",
    "phi": r"$k_\phi$",
    "sum": r"$k_{sum}$",
    "bak": "BAK",
    "pibo": r"$\pi$BO",
    "bak_pibo": r"BAK+$\pi$BO",
}
Stats = dict  # method -> (mean, lo, hi) per trial


def curve_stats(curves: dict[str, np.ndarray]) -> Stats:
    """Per method: the mean best cost per trial and its 95 % t-band (the lower end clipped at 0)."""
    out = {}
    for m, c in curves.items():
        mean, half = mean_ci(c)
        out[m] = (mean, np.maximum(mean - half, 0.0), mean + half)
    return out


def y_scale(stats: Stats, squash: float = 0.05) -> tuple[str, dict[str, float]]:
    """The y axis for ``stats``: linear, or symmetric-log when every method ends below ``squash`` of the
    largest mean (on a linear axis the curves would all lie flat on 0, as Branin's do); its linear part
    spans the decade below the smallest positive final mean (the bands are clipped at 0)."""
    top = max(float(np.max(mean)) for mean, _, _ in stats.values())
    finals = np.array([float(mean[-1]) for mean, _, _ in stats.values()])
    if top <= 0 or finals.max() >= squash * top:
        return "linear", {}
    positive = finals[finals > 0]
    floor = positive.min() if len(positive) else squash * top
    return "symlog", {"linthresh": float(10 ** np.floor(np.log10(floor)))}


def plot_curves(stats: Stats, title: str, out: Path, ax=None, legend: bool = True) -> None:
    """Mean best cost so far per method with its band; the legend beside the axes, never over a curve."""
    plt = pyplot()
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=120)
    for z, (m, (mean, lo, hi)) in enumerate(stats.items()):
        colour, dash = STYLE.get(m, (None, "-"))
        t = np.arange(1, len(mean) + 1)
        ax.plot(t, mean, color=colour, ls=dash, label=LABEL.get(m, m), lw=1.7, zorder=3 + z)
        ax.fill_between(t, lo, hi, color=colour, alpha=0.15, lw=0, zorder=1)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("trial")
    scale, kw = y_scale(stats)
    ax.set_yscale(scale, **kw)
    note = f", symlog: linear below {kw['linthresh']:g}" if kw else ""
    ax.set_ylabel(f"best cost so far\n(mean, 95 % t-band clipped at 0{note})", fontsize=8)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0), handlelength=3.2)
    if own:
        fig.tight_layout()
        save_png(fig, out, bbox_inches="tight")


def curve_rows(curves: dict[str, np.ndarray], **extra: Any) -> list[dict[str, Any]]:
    """The CSV rows of :func:`curve_stats` (what :func:`read_stats` reads back)."""
    rows = []
    for m, (mean, lo, hi) in curve_stats(curves).items():
        for t in range(len(mean)):
            rows.append(
                {
                    **extra,
                    "method": m,
                    "trial": t + 1,
                    "mean": round(float(mean[t]), 6),
                    "lo": round(float(lo[t]), 6),
                    "hi": round(float(hi[t]), 6),
                }
            )
    return rows


def plot_study(panels: dict[tuple[str, str], Stats], out: Path, runs: int, engine: str = "") -> None:
    """The φ-quality study: a row per benchmark, a column per φ variant, one legend for the figure."""
    plt = pyplot()

    benches = sorted({b for b, _ in panels}, key=list(NAMES).index)
    variants = [v for v in PHI_VARIANTS if any(vv == v for _, vv in panels)]
    fig, axes = plt.subplots(
        len(benches), len(variants), figsize=(3.6 * len(variants), 3.0 * len(benches) + 0.6), dpi=110, squeeze=False
    )
    for i, b in enumerate(benches):
        for j, v in enumerate(variants):
            if (b, v) in panels:
                plot_curves(panels[(b, v)], f"{b}, φ {v}", out, ax=axes[i, j], legend=False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="upper center",
        ncol=len(labels),
        fontsize=8,
        frameon=False,
        handlelength=3.2,
        bbox_to_anchor=(0.5, 1.0),
    )
    fig.suptitle(f"φ-quality study: {runs} runs per curve" + (f"; {engine}" if engine else ""), fontsize=10, y=1.03)
    fig.tight_layout(rect=(0, 0, 1, 0.965))
    save_png(fig, out, bbox_inches="tight")


def read_stats(path: Path) -> dict[tuple[str, str], Stats]:
    """The statistics a curve CSV (:func:`curve_rows`) holds, keyed by (bench, variant) ("" where absent)."""
    acc: dict[tuple[str, str], dict[str, list]] = {}
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            key = (r.get("bench", ""), r.get("variant", ""))
            acc.setdefault(key, {}).setdefault(r["method"], []).append(
                (int(r["trial"]), float(r["mean"]), float(r["lo"]), float(r["hi"]))
            )
    out = {}
    for key, methods in acc.items():
        out[key] = {}
        for m, rows in methods.items():
            a = np.array(sorted(rows))
            out[key][m] = (a[:, 1], a[:, 2], a[:, 3])
    return out


def engine_label(engine: str) -> str:
    """How a suite's GP was fitted and its acquisition optimised (``bo.engine``), for figure titles."""
    fit, acq = ENGINES[engine]
    return f"engine {engine}: GP fit {fit}, acquisition {acq}"


def redraw(folder: Path, engine: str) -> list[Path]:
    """Every figure of a BO report folder drawn again from its committed CSVs (the runs' statistics)."""
    folder = Path(folder)
    made = []
    for f in sorted(folder.glob("*.csv")):
        stats = read_stats(f)
        if f.stem == "phi_study":
            runs = _runs(folder, f.stem)
            plot_study(stats, f.with_suffix(".png"), runs, engine)
        else:
            plot_curves(stats[("", "")], bench_title(f.stem, _runs(folder, f.stem), engine), f.with_suffix(".png"))
        made.append(f.with_suffix(".png"))
    return made


def bench_title(name: str, runs: int | None, engine: str) -> str:
    return f"{name}: mean of {runs} runs, 95 % CI\n{engine}"


def _runs(folder: Path, name: str) -> int | None:
    s = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    if name == "phi_study":
        first = next(iter(next(iter(s.get("phi_study", {}).values())).values()))
    else:
        first = s[name]
    return next(iter(first.values()))["runs"]
