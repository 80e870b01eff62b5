"""The learned prior's diagnosis figure, from a committed evaluation folder (no rerun).

    python scripts/diagnose.py reports/paper/learn/objects     # → reports/paper/learn/objects/diagnosis.png

Top: the learning curves of the train stage's ``history`` (``train.json``) — each ξ's squared error and
each task's BCE, on the training batches (solid) and on the validation set (dashed), per epoch. Bottom: the
RMSE of ξ2 by the grasp's simulated outcome and by its standoff, for the network and every baseline
(``synthetic_eval.json``'s ``diagnosis``). docs/model.md reads it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from bakgrasp import catalog
from bakgrasp.plotting import pyplot, save_png

PREDICTORS = {"network": "TOG-CNN", "nearest": "nearest", "grasp_knn": "soft k-NN", "local_knn": "local k-NN"}


def _curves(ax, history: list[dict], keys: list[str], labels: list[str], ylabel: str) -> None:
    epochs = [h["epoch"] + 1 for h in history]
    colours = pyplot().rcParams["axes.prop_cycle"].by_key()["color"]
    for c, (key, label) in enumerate(zip(keys, labels)):
        for split, dash in (("train", "-"), ("val", "--")):
            ys = [h.get(f"{split}_{key}", np.nan) for h in history]
            if np.isfinite(ys).any():
                ax.plot(epochs, ys, dash, color=colours[c % len(colours)], label=f"{label} ({split})")
    ax.set_xlabel("epoch")
    ax.set_ylabel(ylabel)
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)


def _bars(ax, groups: dict[str, dict], title: str) -> None:
    names = list(groups)
    width = 0.8 / len(PREDICTORS)
    for p, (key, label) in enumerate(PREDICTORS.items()):
        ax.bar(np.arange(len(names)) + (p - 1.5) * width, [groups[n][key][1] for n in names], width, label=label)
    ax.set_xticks(np.arange(len(names)), [f"{n}\n({groups[n]['grasps']:,})" for n in names], fontsize=8)
    ax.set_ylabel("ξ2 RMSE")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7)


def draw(folder: Path) -> Path:
    history = json.loads((folder / "train.json").read_text())["history"]
    diag = json.loads((folder / "synthetic_eval.json").read_text())["diagnosis"]
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    _curves(axes[0, 0], history, ["xi1_mse", "xi2_mse", "xi3_mse"], ["ξ1", "ξ2", "ξ3"], "squared error")
    tasks = [t for t in catalog.TASKS if any(f"val_bce_{t}" in h for h in history)]
    _curves(axes[0, 1], history, [f"bce_{t}" for t in tasks], tasks, "BCE")
    _bars(axes[1, 0], diag["by_outcome"], "by simulated outcome (grasps)")
    _bars(axes[1, 1], {f"d = {float(k) * 100:.1f} cm": v for k, v in diag["by_standoff"].items()}, "by standoff")
    fig.suptitle(f"{folder}: learning curves (solid train, dashed validation) and where the ξ2 error is")
    fig.tight_layout()
    return save_png(fig, folder / "diagnosis.png", dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    print(draw(Path(sys.argv[1])))
