"""The emulated cell calibrated against the paper's Table 3 (#31, item 3), on dev draws.

Declared in ``emulate.calibration`` before any calibration run (:mod:`bakgrasp.emulate.calibration`): the
split of Table 3's 15 pairs into ``fit_pairs`` and ``check_pairs``, the free ``dials`` and their levels
(a full grid), the target (the per-execution distribution of top-10's scores on the fit pairs) and the
loss (total variation).  A *unit* is one (grid point, dev draw, pair): the emulate stage's scene with the
grid point's dials (:func:`.emulate.unit_scene`), the planner's perception, and top-10 executed once on
the cell, the object re-placed before every execution as in the study.  Units are written atomically to
``data/emulate_calibration/<point>/pairs/<draw>/<object>__<task>.json`` with the hash of everything that made
them, so a killed run resumes.

1. **fit** — every grid point on the fit pairs (the only rows of Table 3 the fit can open);
2. **check** — the chosen point on the check pairs, and the cell's defaults there too;
3. **adoption** — :func:`~bakgrasp.emulate.calibration.adopt`, the declared rule: the chosen point replaces
   the defaults iff its check-pair score classes lie nearer the robot's.

Report: ``reports/emulate_fidelity/calibration.json`` (the declaration, the grid's losses, the chosen point,
``check.p_score4`` and ``check.success_within_10`` with pair-clustered intervals beside the paper's,
provenance) and ``calibration_units.csv`` (every unit's ten scores)::

    python -m bakgrasp.pipeline.emulate_calibration --params params.yaml
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import time
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from ..config import load_params, settings
from ..emulate import calibration as cal
from ..emulate.experiments import run_topk
from ..io import write_csv, write_json
from .emulate import PARAMS as STAGE_PARAMS
from .emulate import (
    pair_planner,
    pair_seed,
    perceive_unit,
    run_units,
    stage_settings,
    unit_runner,
    unit_scene,
    warm_up,
)
from .stage import provenance

log = logging.getLogger(__name__)
KEYS = ("emulate.calibration",)
CODE = ("emulate/calibration.py", "pipeline/emulate_calibration.py")
GOALS = {"p_score4": (0.56, 0.10), "success_within_10": 0.80}  # #31: within ±10 points of 56 %; ≥ 80 % of units


def calibration_unit(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: one unit's top-10 on the cell (the emulate stage's scene and perception, one run)."""
    cfg, (name, task), draw = job["cfg"], job["pair"], int(job["draw"])
    st, spec, ex = stage_settings(cfg), cfg.gripper, cfg.emulate.experiments
    planner = pair_planner(cfg, job["model"])
    warm_up(st["perception"])
    t0 = time.perf_counter()
    cell, _, _, depth = unit_scene(st, spec, name, draw, job["meshes"], planner.space.max_standoff)
    try:
        per, F = perceive_unit(planner, depth, st, pair_seed(draw, name, task), task)
        runner = unit_runner(cell, per, planner, name, task, st, spec, draw)
        if len(planner.pool(per)):
            scores = run_topk(runner, planner, per, F, task, ex.topk, ex.plan_filter, 1)[0]
        else:  # every candidate collides with the table: ten No plans, as the emulate stage scores it
            scores = [0.0] * ex.topk
        res = {
            "params_hash": job["hash"],
            "object": name,
            "task": task,
            "draw": draw,
            "scores": [float(s) for s in scores],
            "seconds": round(time.perf_counter() - t0, 2),
        }
        write_json(job["out"], res)
    finally:
        cell.close()
    return res


def variant(base: Any, point: dict[str, Any], pairs: list[str], eod: str) -> Any:
    """``base`` with the grid point's dials, the pairs and the EOD variants set (a new params mapping)."""
    d = OmegaConf.to_container(base, resolve=True)  # a new mapping: base is left as it is
    d["emulate"]["pairs"] = list(pairs)
    d["emulate"]["study"]["eod"] = eod
    for key, value in point.items():
        section, name = key.split(".")
        d["emulate"][section][name] = list(value) if isinstance(value, tuple) else value
    return OmegaConf.create(d)


def point_name(point: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(point, sort_keys=True, default=list).encode()).hexdigest()[:10]


def evaluator(base: Any, draws: list[int], eod: str, folder: Path, record: list[dict[str, Any]]):
    """The fit's :data:`~bakgrasp.emulate.calibration.Evaluate`: a grid point's units on the given pairs;
    every unit's scores are appended to ``record`` (the per-unit results file)."""

    def evaluate(point: dict[str, Any], pairs) -> dict[str, tuple[str, list[float]]]:
        cfg = settings(variant(base, point, list(pairs), eod))
        name = point_name(point)
        units, _, _ = run_units(
            cfg, folder / name, desc="calibration", worker=calibration_unit, draws=draws, keys=KEYS, code=CODE
        )
        for k, u in units.items():
            record.append({"point": name, "unit": k, **{f"t{i + 1}": s for i, s in enumerate(u["scores"])}})
        return {k: (k.split("/", 1)[1], u["scores"]) for k, u in units.items()}

    return evaluate


def defaults_point(cfg: Any, dials: list[cal.Dial]) -> dict[str, Any]:
    """The cell's current values of the dials (``cfg`` validated), in the grid's form."""
    out = {}
    for d in dials:
        section, name = d.key.split(".")
        value = getattr(getattr(cfg.emulate, section), name)
        out[d.key] = list(value) if isinstance(value, tuple) else value
    return out


def run_calibration(base: Any) -> dict[str, Any]:
    cfg = settings(base)
    c = cfg.emulate.calibration
    draws = list(cfg.emulate.study.dev_seeds[: c.draws])  # dev draws only: never a report seed
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    dials = [cal.Dial(d.key, tuple(d.levels)) for d in c.dials]
    record: list[dict[str, Any]] = []
    evaluate = evaluator(base, draws, c.eod, data / "emulate_calibration", record)
    fitted = cal.fit(dials, evaluate, cal.PaperTable(c.fit_pairs))  # Table 3 opened for the fit pairs only
    for f in fitted["grid"]:
        f["name"] = point_name(f["point"])
    checked = {}
    for split, point in (("fit", None), ("check", fitted["chosen"]), ("check-defaults", defaults_point(cfg, dials))):
        if point is not None:
            checked[split] = cal.check(evaluate(point, c.check_pairs), cal.PaperTable(c.check_pairs))
        for row in record:  # the units just run
            row.setdefault("split", split)
    ch = checked["check"]
    goals = {
        "p_score4": abs(ch["p_score4"] - GOALS["p_score4"][0]) <= GOALS["p_score4"][1],
        "success_within_10": ch["success_within_10"] >= GOALS["success_within_10"],
    }
    out = {
        "declaration": OmegaConf.to_container(base.emulate.calibration, resolve=True),
        "draws": draws,
        "classes": list(cal.CLASSES),
        "loss": "total-variation distance of the per-execution score-class shares, pooled over the fit pairs",
        "fit": fitted,
        "check": ch,
        "defaults": {"point": defaults_point(cfg, dials), "check": checked["check-defaults"]},
        "adoption": cal.adopt(ch, checked["check-defaults"]),
        "goals": {"rule": "check.p_score4 within ±10 points of 0.56; check.success_within_10 >= 0.80", **goals},
        "provenance": provenance(cfg, (*STAGE_PARAMS, *KEYS), {"draws": draws}, "float32"),
    }
    out_dir = reports / "emulate_fidelity"
    write_json(out_dir / "calibration.json", out)
    cols = ["split", "point", "unit", *(f"t{i + 1}" for i in range(cfg.emulate.experiments.topk))]
    write_csv(out_dir / "calibration_units.csv", [{k: r.get(k, "") for k in cols} for r in record])
    return out


def main() -> None:
    prog = "python -m bakgrasp.pipeline.emulate_calibration"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = run_calibration(load_params(a.params))
    ch = res["check"]
    log.info(
        "calibration: chosen %s (loss %.3f); check P(4) %.2f %s, success within 10 %.2f %s; paper %.2f / %.2f; "
        "adopted: %s",
        res["fit"]["chosen"],
        res["fit"]["loss"],
        ch["p_score4"],
        ch["p_score4_ci"],
        ch["success_within_10"],
        ch["success_within_10_ci"],
        ch["paper"]["p_score4"],
        ch["paper"]["success_within_10"],
        res["adoption"]["adopted"],
    )


if __name__ == "__main__":
    main()
