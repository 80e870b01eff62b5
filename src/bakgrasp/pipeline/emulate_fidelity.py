"""The agreement ladder (#31) on dev draws: where the dataset simulator and the emulated robot part ways.

Declared in ``emulate.fidelity`` before it is run: the first ``draws`` dev seeds × every pair of
``emulate.pairs`` (a *unit*), in each ``candidates`` of the unit's candidate pool spread evenly over
``bins`` rank bins of the network's ranking (ξ̂2, as top-10 ranks), every one through the ladder's five
rungs (:mod:`bakgrasp.emulate.ladder`: the dataset simulator on the true mesh → the gripper alone with
physics → + table, arm and approach → + perception → + re-placement).  A unit is the emulate stage's scene
(the same drop, hidden physics and depth image: :func:`.emulate.unit_scene`); its candidates are written
atomically to ``data/emulate_fidelity/pairs/<draw>/<object>__<task>.json`` with the hash of everything that
made them, so a killed run resumes.  Reports: ``reports/emulate_fidelity/candidates.csv`` (every candidate's
rungs), ``ladder.json`` (per rung: success
overall, by rank bin and by standoff with Wilson intervals, the unit-clustered rank trend, agreement with
the rung before; the rung where the rank paradox appears; provenance) and ``ladder.png``::

    python -m bakgrasp.pipeline.emulate_fidelity --params params.yaml
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..catalog import EOD
from ..config import load_params, settings
from ..emulate import ladder
from ..emulate.study import replacement
from ..io import write_csv, write_json
from ..planner.perception import verify
from ..planner.ranking import top_k
from ..plotting import pyplot, save_png
from ..sim.world import world as sim_world
from .emulate import PARAMS as STAGE_PARAMS
from .emulate import pair_planner, pair_seed, perceive_unit, run_units, stage_settings, unit_scene, warm_up
from .stage import provenance

log = logging.getLogger(__name__)
KEYS = ("emulate.fidelity", "sim.pad_grid", "sim.block_tol", "sim.patch_tol")  # beyond the emulate stage's
CODE = ("emulate/ladder.py", "pipeline/emulate_fidelity.py")


def ranked_unit(st: dict, spec, planner, name: str, task: str, draw: int, meshes: Path):
    """(a fresh cell with the unit's scene — the emulate stage's, :func:`.emulate.unit_scene` —, the EOD
    instance, its perception scored for ``task``, the candidate pool ranked as top-10 ranks it: ξ̂2,
    highest first).  The caller closes the cell."""
    cell, rec, _, depth = unit_scene(st, spec, name, draw, meshes, planner.space.max_standoff)
    try:
        per, _ = perceive_unit(planner, depth, st, pair_seed(draw, name, task), task)
    except BaseException:
        cell.close()
        raise
    pool = planner.pool(per)
    return cell, rec, per, top_k(per.xi, pool, len(pool))


def ladder_unit(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: one unit's picked candidates through every rung, in a fresh cell with the emulate stage's
    scene; written atomically to its file."""
    cfg, (name, task), draw = job["cfg"], job["pair"], int(job["draw"])
    st, spec, fid = stage_settings(cfg), cfg.gripper, cfg.emulate.fidelity
    planner = pair_planner(cfg, job["model"])
    warm_up(st["perception"])
    t0 = time.perf_counter()
    cell, rec, per, order = ranked_unit(st, spec, planner, name, task, draw, job["meshes"])
    try:
        rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), draw, *map(ord, f"{name}/{task}"), 31]))
        picks = ladder.stratified(len(order), fid.candidates, fid.bins, rng)
        world = sim_world()
        verify(per, order[picks], world, spec, st["perception"])  # palm offsets on the reconstruction itself
        pl = st["study"].placement
        cands = ladder.climb(
            cell,
            per,
            order,
            picks,
            fid.bins,
            task,
            spec,
            cfg.sim,
            world,
            lambda j: replacement(draw, f"{name}/{task}", 0, j, pl.xy, pl.yaw),
        )
        res = {
            "params_hash": job["hash"],
            "object": name,
            "task": task,
            "category": EOD[name].category,
            "draw": draw,
            "variant": rec.variant,
            "pool": int(len(order)),
            "seconds": round(time.perf_counter() - t0, 2),
            "candidates": cands,
        }
        write_json(job["out"], res)
    finally:
        cell.close()
    return res


def run_fidelity(base: Any) -> dict[str, Any]:
    cfg = settings(base)
    fid = cfg.emulate.fidelity
    draws = list(cfg.emulate.study.dev_seeds[: fid.draws])  # dev draws only: never a report seed
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    units, _, _ = run_units(
        cfg, data / "emulate_fidelity", desc="ladder", worker=ladder_unit, draws=draws, keys=KEYS, code=CODE
    )
    out = {
        "draws": draws,
        "pairs": sorted({k.split("/", 1)[1] for k in units}),
        "bins": fid.bins,
        "candidates_per_unit": fid.candidates,
        "rule": "the rank paradox appears at the first rung whose rank-trend slope's 95 % interval lies above 0",
        **ladder.summarise(ladder.Records.of(units), fid.bins),
        "unit_seconds": round(float(np.mean([u["seconds"] for u in units.values()])), 2) if units else None,
        "provenance": provenance(cfg, (*STAGE_PARAMS, *KEYS), {"draws": draws}, "float32"),
    }
    write_json(reports / "emulate_fidelity" / "ladder.json", out)
    write_csv(reports / "emulate_fidelity" / "candidates.csv", candidate_rows(units))  # the per-unit results
    plot_ladder(out, reports / "emulate_fidelity" / "ladder.png")
    return out


def candidate_rows(units: dict[str, dict]) -> list[dict[str, Any]]:
    """One row per candidate of every unit: where it ranks, its standoff and palm offsets, every rung's score
    and reason — what ``ladder.json`` is computed from (:meth:`.ladder.Records.of`)."""
    return [
        {
            "unit": u,
            "rank": c["rank"],
            "rank_frac": c["rank_frac"],
            "rank_bin": c["rank_bin"],
            "standoff": c["standoff"],
            "palm_offset_true": c["palm_offset"]["true"],
            "palm_offset_perceived": c["palm_offset"]["perceived"],
            **{f"{g}_score": c["rungs"][g]["score"] for g in ladder.RUNGS},
            **{f"{g}_reason": c["rungs"][g]["reason"] for g in ladder.RUNGS},
        }
        for u, r in units.items()
        for c in r["candidates"]
    ]


def _num(values) -> np.ndarray:
    """Floats, NaN where the report has None (undefined: an empty bin, one class only)."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_ladder(m: dict[str, Any], path: Path) -> None:
    """Per rung: success by the network's rank bin and by standoff (95 % Wilson bands), and each rung's
    agreement with the one before it."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(ladder.RUNGS)))
    for i, (g, c) in enumerate(zip(ladder.RUNGS, colours)):
        r, dodge = m["rungs"][g], (i - 2) * 0.06  # rungs that agree would hide one another
        for ax, rows, xs in (
            (axes[0], r["by_rank_bin"], np.arange(1, m["bins"] + 1) + dodge),
            (axes[1], list(r["by_standoff"].values()), np.arange(len(r["by_standoff"])) + 0.5 + dodge),
        ):
            y, lo, hi = (100 * _num([v["success"], *v["ci"]][k] for v in rows) for k in (0, 1, 2))
            ax.plot(xs, y, "o-", color=c, label=f"{g} ({100 * _num([r['success']])[0]:.0f} %)")
            ax.fill_between(xs, lo, hi, color=c, alpha=0.12)
    axes[0].set_xlabel("network rank bin (1 = its favourites, ξ̂2)")
    axes[1].set_xlabel("standoff d, 1 cm bins (cm)")
    for ax in axes[:2]:
        ax.set_ylabel("success (score 4), %")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, title="rung (overall)", title_fontsize=8)
    steps = [g for g in ladder.RUNGS if "vs_previous" in m["rungs"][g]]
    same = [100 * m["rungs"][g]["vs_previous"]["same_success"] for g in steps]
    kappa = [m["rungs"][g]["vs_previous"]["kappa"] for g in steps]
    x = np.arange(len(steps))
    axes[2].bar(x, same, color="tab:blue", label="same success as the rung before (%)")
    for i, k in enumerate(_num(kappa)):
        axes[2].text(i, same[i] + 1.5, f"κ {k:.2f}", ha="center", fontsize=8)
    axes[2].set_xticks(x, [f"{a}\n→ {b}" for a, b in zip(ladder.RUNGS, steps)], fontsize=8)
    axes[2].set_ylim(0, 105)
    axes[2].set_ylabel("agreement, %")
    axes[2].legend(fontsize=8, loc="lower left")
    fig.suptitle(
        f"Agreement ladder: dev draws {m['draws']}, {m['units']} units, {m['candidates']} candidates; "
        f"rank paradox at: {m['paradox_rung'] or 'no rung'}",
        fontsize=11,
    )
    fig.tight_layout()
    save_png(fig, path, dpi=120)


def main() -> None:
    prog = "python -m bakgrasp.pipeline.emulate_fidelity"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = run_fidelity(load_params(a.params))
    log.info(
        "ladder: %d units, %d candidates; the rank paradox at %s", res["units"], res["candidates"], res["paradox_rung"]
    )


if __name__ == "__main__":
    main()
