"""Figures of the simulated dataset, as the paper's data-generation figure: grasp points by ξ2 and by task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Patch

from .. import catalog
from ..grasp import Grasps
from ..objects.gallery import equal_axes
from ..objects.store import ObjectRecord
from ..plotting import pyplot, save_png
from .kinematic import OUTCOMES

PREFERRED = ("mug", "hammer", "spatula", "screwdriver", "knife", "pan", "spoon", "scissors")


def _task_for(category: str) -> str:
    tasks = catalog.get(category).tasks
    return next((t for t in tasks if t != "handover"), tasks[0])


def render_figures(tables: list[Path], objects_dir: Path, out_dir: Path, n_objects: int = 4) -> None:
    plt = pyplot()

    # a spread of categories with distinct tasks first (the first table of each), up to n_objects
    by_cat: dict[str, Path] = {}
    for t in tables:
        with np.load(t, allow_pickle=False) as z:
            by_cat.setdefault(str(z["category"]), t)
    order = [c for c in PREFERRED if c in by_cat] + [c for c in by_cat if c not in PREFERRED]
    picked = [by_cat[c] for c in order[:n_objects]]

    fig = plt.figure(figsize=(8.0, 2.7 * len(picked)), dpi=110)
    for i, t in enumerate(picked):
        with np.load(t, allow_pickle=False) as z:
            x, xi, zeta, oid = z["x"], z["xi"], z["zeta"], str(z["object_id"])
        rec = ObjectRecord.load(objects_dir / f"{oid}.npz")
        first = slice(0, None, 9)  # ψ = 0, d = 0 of every point
        p = Grasps.from_array(x[first]).point
        task = _task_for(rec.category)
        z_t = zeta[first, catalog.TASK_INDEX[task]]
        for j, (vals, cmap, title) in enumerate(
            ((xi[first, 1], "viridis", "ξ2 (distance from CoM)"), (z_t.astype(float), "RdYlGn", f"suitable for {task}"))
        ):
            ax = fig.add_subplot(len(picked), 2, 2 * i + j + 1, projection="3d")
            sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=vals, cmap=cmap, s=9, vmin=0, vmax=1, depthshade=True)
            equal_axes(ax, rec.vertices, view=(25.0, -60.0), zoom=1.5)
            ax.set_title(f"{oid}: {title}", fontsize=8)
            if j == 0:
                xi_points = sc
            elif i == 0:
                cm = plt.get_cmap(cmap)
                fig.legend(
                    handles=[Patch(color=cm(1.0), label="suitable"), Patch(color=cm(0.0), label="not suitable")],
                    loc="lower center",
                    bbox_to_anchor=(0.75, 0.0),
                    ncol=2,
                    fontsize=8,
                    frameon=False,
                )
    fig.subplots_adjust(left=0.0, right=1.0, top=0.97, bottom=0.06, wspace=0.02, hspace=0.12)
    # one colour scale for every ξ2 panel, under its column: a bar beside a 3-D panel covers its points
    cax = fig.add_axes((0.1, 0.035, 0.3, 0.012))
    fig.colorbar(xi_points, cax=cax, orientation="horizontal").set_label("ξ2 (0–1), left column", fontsize=8)
    save_png(fig, out_dir / "grasps.png", bbox_inches="tight")

    xi_all, oc_all = [], []
    for t in tables:
        with np.load(t, allow_pickle=False) as z:
            oc_all.append(z["outcome"])
            xi_all.append(z["xi"][z["outcome"] == 3])
    xi_all = np.concatenate(xi_all) if xi_all else np.zeros((0, 3))
    oc_all = np.concatenate(oc_all)
    fig, axes = plt.subplots(1, 4, figsize=(13, 2.8), dpi=110)
    for k, name in enumerate(("ξ1 isotropy", "ξ2 CoM distance", "ξ3 finger posture")):
        axes[k].hist(xi_all[:, k], bins=40, range=(0, 1), color=f"C{k}")
        axes[k].set_title(f"{name} (grasps only)", fontsize=9)
        axes[k].set_xlabel(name.split()[0], fontsize=8)
        axes[k].set_ylabel("grasps", fontsize=8)
    counts = np.bincount(oc_all, minlength=len(OUTCOMES))
    axes[3].bar(range(len(OUTCOMES)), counts, color="0.5")
    axes[3].set_xticks(range(len(OUTCOMES)), OUTCOMES, fontsize=7, rotation=30, ha="right")
    axes[3].set_ylabel("grasps", fontsize=8)
    axes[3].set_title(f"outcomes of {len(oc_all):,} grasps", fontsize=9)
    fig.tight_layout()
    save_png(fig, out_dir / "xi_hist.png")
