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


def pr_figure(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
    for name, (y, s) in curves.items():
        if y.min() == y.max():
            continue
        p, r, _ = precision_recall_curve(y, s)
        ax.plot(r, p, label=f"{name} ({int(y.sum())}/{len(y)} positive)")
    y = np.concatenate([c[0] for c in curves.values()])
    s = np.concatenate([c[1] for c in curves.values()])
    p, r, _ = precision_recall_curve(y, s)
    ax.plot(r, p, "k--", lw=2, label="overall (pooled)")
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02),
           title="Task suitability ζ̂ on the test objects")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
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
    fig = plt.figure(figsize=(7.4, 3.3 * len(picked)), dpi=110)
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
        fig.colorbar(sc, ax=ax, shrink=0.6)
        ax = fig.add_subplot(len(picked), 2, 2 * r + 2, projection="3d")
        cand = np.nonzero(z_hat[:, t] > 0.5)[0]
        top = cand[np.argsort(-xi_hat[cand, 1], kind="stable")[:k]]
        ax.scatter(*p.T, c="0.85", s=2)
        if len(top):
            sc = ax.scatter(*p[top].T, c=xi_hat[top, 1], cmap="viridis", vmin=0, vmax=1, s=10)
            fig.colorbar(sc, ax=ax, shrink=0.6)
        equal_axes(ax, p)
        ax.set_title(f"top {len(top)} by ξ̂2 with ζ̂ > 0.5", fontsize=8)
    save_png(fig, path, bbox_inches="tight")
