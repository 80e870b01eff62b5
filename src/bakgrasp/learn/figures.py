"""Evaluation figures: PR curves per task, and test objects coloured by predicted ζ̂ and by ξ̂2 (top-k)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import catalog
from ..grasp import Grasps
from ..objects.gallery import equal_axes
from ..plotting import pyplot, save_png
from ..sim.figures import PREFERRED, _task_for
from .evaluate import interpolated_curve

DASHES = ["-", (0, (5, 2)), (0, (1, 1.2)), (0, (6, 2, 1.5, 2)), (0, (3, 1)), (0, (8, 2, 1.5, 2, 1.5, 2))]


def pr_figure(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str = "test objects") -> None:
    """Interpolated precision (the best at recall ≥ r, as ``pr.csv``) against recall of ζ̂ per task and pooled:
    the whole curve, and beside it the top-right corner where good rankings crowd (recall ≥ 0.5).  The frame
    stops above precision 1, so a perfect ranking's line stays in view."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.4), dpi=110)
    drawn = []
    for i, (name, (y, sc)) in enumerate(curves.items()):
        if y.min() == y.max():
            continue
        r, p = interpolated_curve(y, sc)
        drawn.append(
            (
                r,
                p,
                dict(
                    color=f"C{i}",
                    ls=DASHES[i % len(DASHES)],
                    lw=1.5,
                    label=f"{name} ({int(y.sum())}/{len(y)} positive)",
                ),
            )
        )
    y = np.concatenate([c[0] for c in curves.values()])
    sc = np.concatenate([c[1] for c in curves.values()])
    r, p = interpolated_curve(y, sc)
    drawn.append((r, p, dict(color="k", ls="--", lw=2, label="overall (pooled)")))
    band = [pp[(rr >= 0.5) & (rr <= 0.98)] for rr, pp, _ in drawn]  # the tail at recall 1 is the prevalence
    lo = min((float(b.min()) for b in band if len(b)), default=0.0)
    for ax, (xlim, ylim) in zip(
        axes, (((0, 1.0), (0, 1.06)), ((0.5, 1.0), (max(0.0, lo - 0.01), 1 + max(0.01, (1 - lo) * 0.06))))
    ):
        for rr, pp, kw in drawn:
            ax.step(rr, pp, where="post", **kw)
        ax.axhline(1.0, color="0.75", lw=0.6, zorder=0)
        ax.set(xlabel="recall", ylabel="interpolated precision", xlim=xlim, ylim=ylim)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Task suitability ζ̂: {title}", fontsize=10)
    axes[1].set_title("the same, zoomed (recall ≥ 0.5)", fontsize=10)
    axes[0].legend(fontsize=7, loc="lower left")
    save_png(fig, path, bbox_inches="tight")


def objects_figure(
    shards, scored: list[tuple[int, np.ndarray, np.ndarray]], path: Path, n: int = 4, k: int = 100
) -> None:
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
        ax.set_title(f"{o['object_id']}: predicted suitability ζ̂ for {task}", fontsize=8)
        fig.colorbar(sc, ax=ax, shrink=0.6).set_label(f"ζ̂ ({task})", fontsize=8)
        ax = fig.add_subplot(len(picked), 2, 2 * r + 2, projection="3d")
        ax.computed_zorder = False  # draw order, not depth: the top-k stay above the grey rest
        cand = np.nonzero(z_hat[:, t] > 0.5)[0]
        top = cand[np.argsort(-xi_hat[cand, 1], kind="stable")[:k]]
        ax.scatter(*p.T, c="0.85", s=2, alpha=0.6, depthshade=False)
        if len(top):
            v = xi_hat[top, 1]
            sc = ax.scatter(
                *p[top].T,
                c=v,
                cmap="viridis",
                vmin=float(v.min()),
                vmax=max(float(v.max()), float(v.min()) + 1e-3),
                s=22,
                edgecolors="k",
                linewidths=0.4,
                depthshade=False,
            )
            fig.colorbar(sc, ax=ax, shrink=0.6).set_label("ξ̂2 (predicted lift stability)", fontsize=8)
            ax.set_title(f"top {len(top)} by ξ̂2 among ζ̂ > 0.5 (grey: the rest)", fontsize=8)
        else:
            ax.set_title(f"no grasp with ζ̂ > 0.5 for {task}", fontsize=8)
        equal_axes(ax, p)
    fig.subplots_adjust(left=0.0, right=0.97, top=0.97, bottom=0.02, wspace=0.05, hspace=0.12)
    save_png(fig, path, bbox_inches="tight")
