"""Reports of the ``emulate`` stage: ``reports/emulate.json``, the top-10 table, BO curves, snapshots.

Kept apart from the experiments so that changing a figure does not invalidate the per-pair results
(the stage's resume hash covers the code that makes them, not this file).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ..grasp import Grasps
from ..io import atomic_open, atomic_path, write_json
from ..plotting import pyplot, save_png
from .cell import SNAPSHOT_ELEVATION, SNAPSHOT_VIEWS, SUCCESS
from .clustered import cluster_bootstrap
from .experiments import ExperimentSettings


def succeeded(scores) -> np.ndarray:
    """bool per run of ``scores`` ([runs, trials], or one run [trials]): a Success within the trials."""
    return np.atleast_2d(np.asarray(scores, dtype=np.float64)).max(axis=-1, initial=0.0) >= SUCCESS


def _topk_success(runs: list[list[float]]) -> np.ndarray:
    """bool per top-10 run (runs may be shorter than k where fewer candidates were left)."""
    return np.asarray([max(r, default=0.0) >= SUCCESS for r in runs])


def summarise(results: dict[str, dict], exp: ExperimentSettings, seed: int, d_max: float) -> dict[str, Any]:
    """The stage summary; ``d_max``: the largest standoff BO searches (the grasp space's robot range)."""
    topk = {k: v["topk"] for k, v in results.items()}  # per unit: [runs][≤ k] scores
    bo = {k: {m: np.mean(np.asarray(runs), axis=0).tolist() for m, runs in v["bo"].items()} for k, v in results.items()}
    rate = {"topk": float(np.mean(np.concatenate([_topk_success(s) for s in topk.values()]))) if topk else 0.0}
    mean_best = {}
    for m in exp.methods:
        runs = [np.asarray(v["bo"][m]) for v in results.values()]
        if runs:
            allr = np.concatenate(runs)
            rate[m] = float(np.mean(succeeded(allr)))
            mean_best[m] = allr.mean(axis=0).tolist()
    secs = [v["perception_seconds"]["total"] for v in results.values()]
    ci, diff = success_intervals(results, list(mean_best), seed)
    pooled = by_standoff(results, d_max)
    return {
        "topk": topk,
        "bo": bo,
        "success_rate": rate,
        "success_ci95": ci,
        "minus_topk_ci95": diff,
        "mean_best": mean_best,
        "bo_locality": bo_locality(results, exp.n_init),
        "by_standoff": pooled,
        "by_standoff_by_object": by_standoff_by_object(results, pooled),
        "perception_seconds": {
            "mean": float(np.mean(secs)) if secs else 0.0,
            "max": float(np.max(secs)) if secs else 0.0,
        },
        "pairs": len(results),
        "runs": exp.runs,
        "trials": exp.trials,
    }


def success_intervals(
    results: dict[str, dict], methods: list[str], seed: int, draws: int = 4000
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """95 % percentile-bootstrap intervals, resampling *pairs* (a pair's runs share its scene, so they are
    not independent): per method the success rate, and per BO method its rate minus top-10's on the same
    resampled pairs.  Per pair, every method (top-10 too: its runs differ in the object's placement) counts
    the fraction of its runs with a Success.  Seeded: the same results give the same intervals."""
    if not results:
        return {}, {}
    vals = list(results.values())
    per = {"topk": np.asarray([float(np.mean(_topk_success(v["topk"]))) for v in vals])}
    for m in methods:
        per[m] = np.asarray([float(np.mean(succeeded(v["bo"][m]))) for v in vals])
    idx = np.random.default_rng(seed).integers(0, len(vals), size=(draws, len(vals)))
    means = {m: x[idx].mean(axis=1) for m, x in per.items()}

    def q(a: np.ndarray) -> list[float]:
        return [round(float(v), 4) for v in np.quantile(a, [0.025, 0.975])]

    return ({m: q(a) for m, a in means.items()}, {m: q(means[m] - means["topk"]) for m in methods})


def bo_locality(results: dict[str, dict], n_init: int, radius: float = 0.02) -> dict[str, dict[str, float]]:
    """Where each method's BO trials go while it is still searching (after the ``n_init`` shared ones,
    before the run's first Success) relative to the run's incumbent (the best grasp so far, the earliest
    on ties), from the pairs' ``bo_trace``: the mean distance (cm) of the trial's grasp point p from the
    incumbent's, and the share within ``radius`` of it — exploitation of the incumbent's neighbourhood
    vs exploration.  Methods without traces are left out."""
    out: dict[str, dict[str, float]] = {}
    dist: dict[str, list[float]] = {}
    for r in results.values():
        for m, runs in r.get("bo_trace", {}).items():
            for tr in runs:
                p, y = Grasps.from_array(tr["grasp"]).point, np.asarray(tr["score"], dtype=np.float64)
                for t in range(n_init, len(y)):
                    if y[:t].max() >= SUCCESS:
                        break
                    inc = int(np.argmax(y[:t]))
                    dist.setdefault(m, []).append(float(np.linalg.norm(p[t] - p[inc])))
    for m, d in dist.items():
        a = np.asarray(d)
        out[m] = {
            "trials": int(len(a)),
            "mean_cm": round(float(a.mean()) * 100, 2),
            "within": round(float(np.mean(a < radius)), 4),
            "radius_cm": radius * 100,
        }
    return out


def by_standoff(results: dict[str, dict], d_max: float, width: float = 0.01) -> list[dict[str, Any]]:
    """Outcomes of the executed (planned) grasps of every pair by standoff d in bins of ``width`` up to
    ``d_max`` or the largest d executed (grasps stopped above the table have grown ones): the paper saw
    large standoffs slip.  Shares of No lift, Lift failed, Wrong grasp and Success per d bin."""
    rows = [
        (float(Grasps.from_array(e["grasp"]).standoff[0]), e["score"])
        for r in results.values()
        for e in r.get("log", [])
        if e["score"] >= 1.0
    ]
    top = max([d_max, *(d for d, _ in rows)])
    bins = max(1, int(np.ceil(round(top / width, 6))))
    edges = width * np.arange(bins + 1)
    out = []
    for b in range(bins):
        sc = np.asarray([s for d, s in rows if edges[b] <= d < edges[b + 1] or (b == bins - 1 and d >= edges[-1])])
        n = len(sc)
        out.append(
            {
                "d_cm": [round(edges[b] * 100, 2), round(edges[b + 1] * 100, 2)],
                "executed": n,
                **{
                    name: float(np.mean(sc == v)) if n else 0.0
                    for name, v in (("no_lift", 1.0), ("lift_failed", 2.0), ("wrong_grasp", 3.0), ("success", 4.0))
                },
            }
        )
    return out


def by_standoff_by_object(results: dict[str, dict], pooled: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """:func:`by_standoff` per EOD object (its tasks and draws pooled), on the bins of the ``pooled`` table of
    all pairs: a bin's outcome shares mix objects in the proportions the methods executed them, so an
    object-dependent failure can look like a standoff effect."""
    top = pooled[-1]["d_cm"][1] / 100 - 1e-9 if pooled else 0.0  # every object on the pooled bins
    by_object: dict[str, dict[str, dict]] = {}
    for key, r in results.items():  # "draw/object/task"
        by_object.setdefault(r.get("object", key.split("/")[-2]), {})[key] = r
    return {o: by_standoff(by_object[o], top) for o in sorted(by_object)}


def per_pair_table(results: dict[str, dict], methods: list[str]) -> list[str]:
    """Markdown rows: per pair, top-10's first Success (trial, or –) and each method's runs with a Success."""
    lines = [
        "| draw | object | task | top-10 | " + " | ".join(methods) + " |",
        "|---|---|---|---|" + "---|" * len(methods),
    ]
    for key, r in results.items():
        draw, obj, task = key.split("/")
        ok = _topk_success(r["topk"])
        cells = [f"{int(ok.sum())}/{len(ok)}"]
        for m in methods:
            ok = succeeded(r["bo"][m])
            cells.append(f"{int(ok.sum())}/{len(ok)}")
        lines.append(f"| {draw} | {obj} | {task} | " + " | ".join(cells) + " |")
    return lines


def write_reports(reports: Path, summary: dict, results: dict[str, dict], snap_dir: Path, st: dict) -> None:
    write_json(reports / "emulate.json", summary)
    folder = reports / "emulate"
    k = st["experiments"].topk
    lines = [
        "# Emulated robot experiments: top-10 CNN grasps (paper Table 3 layout)",
        "",
        "Scores: 0–0.99 No plan (fraction of the plan that succeeded), 1 No lift, 2 Lift failed, "
        "3 Wrong grasp, 4 Success. The candidates with ζ̂ > 0.5 after the table filter, by ξ̂2"
        + (", skipping those the planner rejects on the perceived scene" if st["experiments"].plan_filter else "")
        + "; – where fewer candidates were left. The first run of each unit (draw, pair); the object is "
        "re-placed before every execution, so runs differ.",
        "",
        "| draw | object | task | " + " | ".join(str(i + 1) for i in range(k)) + " | success (runs) |",
        "|---|---|---|" + "---|" * k + "---|",
    ]
    for key, r in results.items():
        draw, obj, task = key.split("/")
        first = r["topk"][0] if r["topk"] else []
        cells = [f"{s:.2f}".rstrip("0").rstrip(".") if s < 1 else f"{s:.0f}" for s in first]
        cells += ["–"] * (k - len(cells))  # fewer candidates than k
        ok = _topk_success(r["topk"])
        lines.append(f"| {draw} | {obj} | {task} | {' | '.join(cells)} | {int(ok.sum())}/{len(ok)} |")
    rate = summary["success_rate"]
    ci, diff = summary.get("success_ci95", {}), summary.get("minus_topk_ci95", {})

    def pct(v) -> str:
        return f"{v[0]:+.0%} … {v[1]:+.0%}" if v else "–"

    lines += [
        "",
        "| method | pairs with a Success within 10 trials | 95 % CI | minus top-10, 95 % CI |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {m} | {v:.0%} | {ci[m][0]:.0%} … {ci[m][1]:.0%} | {pct(diff.get(m))} |"
        if m in ci
        else f"| {m} | {v:.0%} | – | – |"
        for m, v in rate.items()
    ]
    lines += ["", "Intervals: bootstrap over pairs (a pair's runs share one scene)."]
    lines += [
        "",
        "Per pair: BO runs with a Success within the trials (of the runs), and the top-10 trial of the first Success:",
        "",
    ] + per_pair_table(results, list(summary["mean_best"]))
    loc = summary.get("bo_locality", {})
    if loc:
        r = next(iter(loc.values()))["radius_cm"]
        lines += [
            "",
            f"Where BO's own trials go while searching (after the {st['experiments'].n_init} shared ones, "
            "before a Success): distance of the grasp point from the run's incumbent (best so far):",
            "",
            f"| method | trials | mean distance (cm) | within {r:g} cm |",
            "|---|---|---|---|",
        ]
        lines += [f"| {m} | {v['trials']} | {v['mean_cm']:.1f} | {v['within']:.0%} |" for m, v in loc.items()]
    if summary.get("by_standoff") and any(b["executed"] for b in summary["by_standoff"]):
        lines += [
            "",
            "Executed grasps of all pairs by standoff d (the paper: large standoffs slip):",
            "",
            "| d (cm) | executed | No lift | Lift failed | Wrong grasp | Success |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {b['d_cm'][0]:g}–{b['d_cm'][1]:g} | {b['executed']} | {b['no_lift']:.0%} | {b['lift_failed']:.0%} "
            f"| {b['wrong_grasp']:.0%} | {b['success']:.0%} |"
            for b in summary["by_standoff"]
        ]
    lines += [
        "",
        f"Perception + scoring: {summary['perception_seconds']['mean']:.2f} s per object on average "
        f"(max {summary['perception_seconds']['max']:.2f} s).",
    ]
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_open(folder / "topk.md", "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    write_bo_curves(summary, folder, st["experiments"].n_init, k)
    snap = folder / "snapshots"
    snap.mkdir(parents=True, exist_ok=True)
    for old in snap.glob("*.png"):
        old.unlink()
    # the best-scoring pairs' snapshots (successes first, one per object), from the per-pair files
    best, shown = [], set()
    for r in sorted((r for r in results.values() if "snapshot" in r), key=lambda r: -r["snapshot"]["score"]):
        if r.get("object") not in shown:
            best.append(r)
            shown.add(r.get("object"))
    for r in best[: st["snapshots"]]:
        src = snap_dir / r["snapshot"]["file"]
        if src.exists():
            with atomic_path(snap / f"{src.stem}__score{r['snapshot']['score']:.0f}.png") as tmp:
                shutil.copyfile(src, tmp)


def write_bo_curves(summary: dict, folder: Path, n_init: int, k: int) -> None:
    """``bo_curves.csv`` (mean best score so far per trial and method) and its figure."""
    rows = ["trial," + ",".join(summary["mean_best"])]
    for t in range(summary["trials"]):
        rows.append(f"{t + 1}," + ",".join(f"{summary['mean_best'][m][t]:.4f}" for m in summary["mean_best"]))
    with atomic_open(folder / "bo_curves.csv", "w") as f:
        f.write("\n".join(rows) + "\n")
    bo_curves_figure(summary, folder / "bo_curves.png", n_init, k)


def clustered_band(a: np.ndarray, pairs: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``a`` [units, trials]: the mean over units and its 95 % pair-clustered bootstrap interval
    (:func:`.clustered.cluster_bootstrap`: the pairs with replacement, then their units) — the study's own
    resampling, since a pair's units share an object and a task."""
    cols = [cluster_bootstrap(a[:, j], pairs) for j in range(a.shape[1])]
    return np.array([m for m, _ in cols]), np.array([ci[0] for _, ci in cols]), np.array([ci[1] for _, ci in cols])


def _unit_curves(summary: dict, k: int) -> tuple[list[str], np.ndarray, dict[str, np.ndarray]]:
    """The units with both curves; per unit top-10's mean best score so far per trial [units, k] (a run with
    fewer candidates than k keeps its best), and each BO method's [units, trials]."""
    units = [u for u in summary["bo"] if summary["topk"].get(u)]
    top = np.array(
        [
            np.mean(
                [
                    np.maximum.accumulate(np.pad(r, (0, k - len(r)), mode="edge") if r else np.zeros(k))
                    for r in summary["topk"][u]
                ],
                axis=0,
            )
            for u in units
        ]
    )
    bo = {m: np.array([summary["bo"][u][m] for u in units]) for m in summary["mean_best"]}
    return units, top, bo


def bo_curves_figure(summary: dict, path: Path, n_init: int, k: int | None = None) -> None:
    """Small multiples: top-10's best score so far, then each BO method's difference from it on the same
    units (mean over units and its 95 % pair-clustered bootstrap band, :func:`clustered_band`; above 0: BO
    ahead).  ``k``: top-k's length (None: the longest top-k run, at least the trials)."""
    plt = pyplot()
    k = k or max([summary["trials"], *(len(r) for runs in summary["topk"].values() for r in runs)])
    units, top, bo = _unit_curves(summary, k)
    methods = list(bo)
    cols = min(4, len(methods) + 1)  # no empty columns when there are fewer panels
    rows = -(-(len(methods) + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.1 * cols, 2.6 * rows), dpi=110, squeeze=False, sharex=True)
    rate = summary["success_rate"]

    pairs = [u.split("/", 1)[-1] for u in units]  # "draw/object/task" → the unit's pair
    n = {m: min(bo[m].shape[1], top.shape[1]) for m in methods}
    bands = {m: clustered_band(bo[m][:, : n[m]] - top[:, : n[m]], pairs) for m in methods}

    def band(ax, stats, colour):
        mean, lo, hi = stats
        t = np.arange(1, len(mean) + 1)
        ax.plot(t, mean, color=colour, lw=1.6, marker="o", ms=3)
        ax.fill_between(t, lo, hi, color=colour, alpha=0.2, lw=0)
        ax.axvline(n_init + 0.5, color="0.6", lw=0.8, ls=":")
        ax.grid(alpha=0.3)

    ax = axes[0, 0]
    band(ax, clustered_band(top, pairs), "k")
    ax.set(ylim=(0, 4.1), ylabel="best score so far (0–4)", title=f"top-10 ({rate.get('topk', 0):.0%} success)")
    lim = max([0.25] + [float(np.abs(np.stack(b)).max()) * 1.15 for b in bands.values()])  # every band in view
    for i, m in enumerate(methods, start=1):
        ax = axes[i // cols, i % cols]
        band(ax, bands[m], f"C{i - 1}")
        ax.axhline(0, color="k", lw=0.9)
        ax.set(ylim=(-lim, lim), title=f"{m} − top-10 ({rate.get(m, 0):.0%} success)")
        if i % cols == 0:
            ax.set_ylabel("difference in best score")
    for j in range(len(methods) + 1, rows * cols):
        axes[j // cols, j % cols].set_axis_off()
        if j >= cols:  # the panel above an empty cell is the last of its column: it carries the trial axis
            axes[j // cols - 1, j % cols].tick_params(labelbottom=True)
            axes[j // cols - 1, j % cols].set_xlabel("trial")
    for ax in axes[-1]:
        ax.set_xlabel("trial")
    for ax in axes.flat:
        ax.title.set_fontsize(9)
    fig.suptitle(
        f"Emulated BO against top-10: {len(top)} units ({len(set(pairs))} pairs) × {summary['runs']} runs; bands: "
        f"95 % pair-clustered bootstrap; dotted: after the CNN's first {n_init} choices BO takes over",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    save_png(fig, path, bbox_inches="tight")


def save_snapshot(img: np.ndarray, path: Path, title: str) -> None:
    """An RGB render [H, W, 3] (the two views of :data:`.cell.SNAPSHOT_VIEWS` side by side) as a titled PNG,
    each view labelled."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4 * img.shape[1] / max(img.shape[0] * 4 / 3, 1), 4.8))
    ax.imshow(img)
    ax.set_axis_off()
    ax.set_title(title)
    w = img.shape[1] / len(SNAPSHOT_VIEWS)
    for i, (_, label) in enumerate(SNAPSHOT_VIEWS):
        ax.text(
            w * (i + 0.02),
            img.shape[0] * 0.03,
            f"view {i + 1}: {label}, {SNAPSHOT_ELEVATION:g}° above the table",
            fontsize=8,
            va="top",
            bbox=dict(facecolor="white", alpha=0.8, lw=0),
        )
        if i:
            ax.axvline(w * i, color="white", lw=2)
    save_png(fig, path, dpi=100, bbox_inches="tight")
