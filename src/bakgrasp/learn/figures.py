"""Evaluation figures: PR curves per task, and test objects coloured by predicted ζ̂ and by ξ̂2 (top-k)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.metrics import precision_recall_curve

from .. import catalog
from ..grasp import Grasps
from ..objects.gallery import equal_axes
from ..plotting import pyplot, save_png
from ..sim.figures import PREFERRED, _task_for


def pr_figure(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str = "test objects") -> None:
    """Precision–recall of ζ̂ per task and pooled: the whole curve, and beside it the top-right corner where
    good rankings crowd (recall ≥ 0.5, precision from the lowest any curve reaches up to recall 0.98)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.4), dpi=110)
    drawn = []
    for name, (y, sc) in curves.items():
        if y.min() == y.max():
            continue
        p, r, _ = precision_recall_curve(y, sc)
        drawn.append((r, p, dict(label=f"{name} ({int(y.sum())}/{len(y)} positive)")))
    y = np.concatenate([c[0] for c in curves.values()])
    sc = np.concatenate([c[1] for c in curves.values()])
    p, r, _ = precision_recall_curve(y, sc)
    drawn.append((r, p, dict(color="k", ls="--", lw=2, label="overall (pooled)")))
    band = [pp[(rr >= 0.5) & (rr <= 0.98)] for rr, pp, _ in drawn]  # the tail at recall 1 is the prevalence
    lo = min((float(b.min()) for b in band if len(b)), default=0.0)
    for ax, (xlim, ylim) in zip(axes, (((0, 1), (0, 1.02)), ((0.5, 1.0), (max(0.0, lo - 0.01), 1.005)))):
        for rr, pp, kw in drawn:
            ax.plot(rr, pp, **kw)
        ax.set(xlabel="recall", ylabel="precision", xlim=xlim, ylim=ylim)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Task suitability ζ̂: {title}", fontsize=10)
    axes[1].set_title("the same, zoomed (recall ≥ 0.5)", fontsize=10)
    axes[0].legend(fontsize=7, loc="lower left")
    save_png(fig, path, bbox_inches="tight")


def objects_figure(shards, scored: list[tuple[int, np.ndarray, np.ndarray]], path: Path, n: int = 4,
                   k: int = 100) -> None:
    """Per test object: grasp points coloured by ζ̂ for its main task, and the top-k grasps by ξ̂2 among
    those with ζ̂ > 0.5 (as the paper's figure of its everyday objects)."""
    plt = pyplot()
    by_cat: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
    for item in scored:
        by_cat.setdefault(shards.objects[item[0]]["category"], item)
    order = [c for c in PREFERRED if c in by_cat] + [c for c in by_cat if c not in PREFERRED]
    picked = [by_cat[c] for c in order[:n]]
    fig = plt.figure(figsize=(8.0, 2.9 * len(picked)), dpi=110)
    for r, (i, xi_hat, z_hat) in enumerate(picked):
        o = shards.objects[i]
        task = _task_for(o["category"])
        t = catalog.TASK_INDEX[task]
        x = np.asarray(shards.x[shards.rows(i)])
        p = Grasps.from_array(x).point
        ax = fig.add_subplot(len(picked), 2, 2 * r + 1, projection="3d")
        sc = ax.scatter(*p.T, c=z_hat[:, t], cmap="RdYlGn", vmin=0, vmax=1, s=4)
        equal_axes(ax, p)
        ax.set_title(f"{o['object_id']}: ζ̂ for {task}", fontsize=8)
        fig.colorbar(sc, ax=ax, shrink=0.6).set_label(f"ζ̂ ({task})", fontsize=8)
        ax = fig.add_subplot(len(picked), 2, 2 * r + 2, projection="3d")
        cand = np.nonzero(z_hat[:, t] > 0.5)[0]
        top = cand[np.argsort(-xi_hat[cand, 1], kind="stable")[:k]]
        ax.scatter(*p.T, c="0.85", s=2)
        if len(top):
            sc = ax.scatter(*p[top].T, c=xi_hat[top, 1], cmap="viridis", vmin=0, vmax=1, s=10)
            fig.colorbar(sc, ax=ax, shrink=0.6).set_label("ξ̂2", fontsize=8)
            ax.set_title(f"top {len(top)} by ξ̂2 with ζ̂ > 0.5 (grey: the rest)", fontsize=8)
        else:
            ax.set_title(f"no grasp with ζ̂ > 0.5 for {task}", fontsize=8)
        equal_axes(ax, p)
    fig.subplots_adjust(left=0.0, right=0.97, top=0.97, bottom=0.02, wspace=0.05, hspace=0.12)
    save_png(fig, path, bbox_inches="tight")
