"""Where a learned prior plus BO beats the CNN's ranking, and where it does not: the sensitivity map.

Declared in ``emulate.sensitivity`` before it is run: two 2-D slices of the hidden-truth dials (friction
× centre-of-mass shift, mass scale × depth-noise scale; three levels each, the middle one the default),
in each cell the first ``draws`` report seeds × every pair, ``runs`` run(s) of top-10 and each of
``methods``.  A cell is an emulate run with those dials (its units kept in
``data/emulate_map/<hash of the cell's emulate settings>/``, so a killed map resumes and the slices' common
default cell runs once); the map is each method's success within
10 trials per cell (``reports/emulate/map.json``) and, per slice, BO-BAK's and πBO's success minus
top-10's on the same units (``reports/emulate/map.png``)::

    python -m bakgrasp.pipeline.sensitivity --params params.yaml
"""

from __future__ import annotations

import argparse
import copy
import logging
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from ..config import load_params, settings
from ..emulate.study import first_successes, study_summary
from ..io import write_json
from ..plotting import pyplot, save_png
from .emulate import run_units
from .stage import section_hash

log = logging.getLogger(__name__)


def cell_params(
    base: Any, key_x: str, x: Any, key_y: str, y: Any, draws: list[int], methods: list[str], runs: int
) -> Any:
    """The params of one map cell: ``base`` with the two dials set, the report draws and methods given."""
    c = copy.deepcopy(base)
    for key, v in ((key_x, x), (key_y, y)):
        OmegaConf.update(c, f"emulate.{key}", list(v) if isinstance(v, (list, tuple)) else v, merge=False)
    OmegaConf.update(c, "emulate.study.seeds", "report", merge=False)
    OmegaConf.update(c, "emulate.study.report_seeds", list(draws), merge=False)
    OmegaConf.update(c, "emulate.experiments.methods", list(methods), merge=False)
    OmegaConf.update(c, "emulate.experiments.runs", int(runs), merge=False)
    return c


def cell_success(results: dict[str, dict], methods: list[str], trials: int, seed: int) -> dict[str, Any]:
    """Per method (top-10 included) success within the trials over a cell's unit-runs, and for each BO
    method and random search the paired difference with top-10 (diff, bootstrap 95 % CI over units,
    Holm-adjusted signed-rank p: :func:`.study.study_summary`)."""
    if not results:
        return {m: {"success": float("nan")} for m in ["topk", *methods]}
    st = study_summary(first_successes(results, ["topk", *methods]), trials, seed, resamples=2000)
    return {
        m: {"success": v["success"], **({"vs_topk": v["vs_topk"]} if "vs_topk" in v else {})}
        for m, v in st["methods"].items()
    }


def run_sensitivity(base: Any) -> dict[str, Any]:
    cfg = settings(base)
    sens = cfg.emulate.sensitivity
    draws = list(cfg.emulate.study.report_seeds[: sens.draws])
    methods = list(sens.methods)
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    out: dict[str, Any] = {
        "draws": draws,
        "runs": sens.runs,
        "methods": ["topk", *methods],
        "pairs": cfg.emulate.pairs if isinstance(cfg.emulate.pairs, str) else list(cfg.emulate.pairs),
        "slices": [],
    }
    for k, sl in enumerate(sens.slices):
        cells = []
        for iy, yv in enumerate(sl.y.levels):
            for ix, xv in enumerate(sl.x.levels):
                c = settings(cell_params(base, sl.x.key, xv, sl.y.key, yv, draws, methods, sens.runs))
                name = f"s{k}_x{ix}_y{iy}"
                # a cell's folder is named by its emulate settings: the slices' shared default cell runs once
                folder = data / "emulate_map" / section_hash(c, ("emulate",))
                results, _, _ = run_units(c, folder, desc=f"map {name}")
                stats = cell_success(results, methods, c.emulate.experiments.trials, c.seed)
                cells.append(
                    {
                        "ix": ix,
                        "iy": iy,
                        "x": xv,
                        "y": yv,
                        "units": len(results),
                        "success": {m: v["success"] for m, v in stats.items()},
                        "stats": stats,
                    }
                )
                log.info("map %s (%s=%s, %s=%s): %s", name, sl.x.key, xv, sl.y.key, yv, cells[-1]["success"])
        out["slices"].append(
            {"x": sl.x.key, "y": sl.y.key, "x_levels": list(sl.x.levels), "y_levels": list(sl.y.levels), "cells": cells}
        )
    write_json(reports / "emulate" / "map.json", out)
    plot_map(out, reports / "emulate" / "map.png")
    return out


def _label(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return f"{v[0]:g}" if v[0] == v[1] else f"{v[0]:g}–{v[1]:g}"
    return f"{v:g}"


def plot_map(m: dict[str, Any], path: Path, compare: tuple[str, ...] = ("bak", "pibo")) -> None:
    """Per slice and compared method, a heat map of its success minus top-10's (blue: BO better), each
    cell annotated with the difference and top-10's own success."""
    plt = pyplot()
    comp = [c for c in compare if c in m["methods"]]
    fig, axes = plt.subplots(
        len(m["slices"]), len(comp), figsize=(5.6 * len(comp), 4.2 * len(m["slices"])), squeeze=False
    )
    fig.subplots_adjust(wspace=0.5, hspace=0.45)
    names = {"bak": "BO-BAK", "pibo": "πBO", "se": "BO se", "random": "random", "phi": "BO phi", "bak_pibo": "BAK+πBO"}
    im = None
    for r, sl in enumerate(m["slices"]):
        nx, ny = len(sl["x_levels"]), len(sl["y_levels"])
        for c, meth in enumerate(comp):
            ax = axes[r][c]
            grid = np.full((ny, nx), np.nan)
            for cell in sl["cells"]:
                s = cell["success"]
                grid[cell["iy"], cell["ix"]] = 100 * (s[meth] - s["topk"])
                ax.text(
                    cell["ix"],
                    cell["iy"],
                    f"{100 * (s[meth] - s['topk']):+.0f}\n(top-10 {100 * s['topk']:.0f} %)",
                    ha="center",
                    va="center",
                    fontsize=8,
                )
            im = ax.imshow(grid, cmap="RdBu", vmin=-50, vmax=50, origin="lower")
            ax.set_xticks(range(nx), [_label(v) for v in sl["x_levels"]])
            ax.set_yticks(range(ny), [_label(v) for v in sl["y_levels"]])
            ax.set_xlabel(sl["x"])
            ax.set_ylabel(sl["y"])
            ax.set_title(f"{names.get(meth, meth)} − top-10 (points)", fontsize=10)
    if im is not None:
        cb = fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8)
        cb.set_label("success within 10 trials minus top-10's (percentage points of unit-runs)")
    fig.suptitle(f"Sensitivity map: report draws {m['draws']}, {m['runs']} run(s) per method and unit", fontsize=11)
    save_png(fig, path, dpi=120, bbox_inches="tight")


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bakgrasp.pipeline.sensitivity", description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = run_sensitivity(load_params(a.params))
    log.info("map: %d slices, %d cells", len(res["slices"]), sum(len(s["cells"]) for s in res["slices"]))


if __name__ == "__main__":
    main()
