"""Why the gripper alone fails where the dataset simulator grasps (#31, the agreement ladder's first step).

    python scripts/ladder_start_contacts.py [--params params.yaml] [--out reports/emulate_fidelity/start_contacts.json]

For every ladder candidate (``reports/emulate_fidelity/candidates.csv``) that the dataset simulator scores a
success: the gripper placed, fingers open, at the dataset's palm pose on the true object as the ladder's
``gripper`` rung starts (table away, no gravity) — how deep its links start inside the object's collision
shapes (PyBullet contact distance) and how far the object is pushed in 0.25 s before any closing.  Grouped by
1 cm standoff bin and the gripper rung's outcome.  Descriptive: it names a mechanism, it judges nothing.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

from bakgrasp.config import load_params, settings
from bakgrasp.grasp import Grasps
from bakgrasp.io import write_json
from bakgrasp.pipeline.emulate import pair_planner, stage_settings, warm_up
from bakgrasp.pipeline.emulate_fidelity import STAGE_KEYS, ranked_unit
from bakgrasp.pipeline.stage import provenance


def start_state(cell, xw: np.ndarray, s: float, steps: int) -> tuple[float, float]:
    """(deepest start penetration in m, the object's displacement in m after ``steps`` steps) of the gripper
    held open at the grasp pose of world grasp ``xw`` at palm offset ``s``."""
    p, cid = cell.p, cell.cid
    cell.reset_object()
    wps = cell.planner.waypoints(xw, s)
    pos, R = wps[cell.st.approach_steps][0], wps[0][1]
    with cell.alone():
        cell._place_gripper(pos, R)
        p.performCollisionDetection(physicsClientId=cid)
        depth = -min([c[8] for c in p.getContactPoints(cell.gripper, cell.obj.body, physicsClientId=cid)], default=0.0)
        c0 = np.array(p.getBasePositionAndOrientation(cell.obj.body, physicsClientId=cid)[0])
        for _ in range(steps):
            cell._place_gripper(pos, R)
            p.stepSimulation(physicsClientId=cid)
        c1 = np.array(p.getBasePositionAndOrientation(cell.obj.body, physicsClientId=cid)[0])
    cell.reset_object()
    return max(depth, 0.0), float(np.linalg.norm(c1 - c0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--out", default="reports/emulate_fidelity/start_contacts.json")
    a = ap.parse_args()
    cfg = settings(load_params(a.params))
    st, spec = stage_settings(cfg), cfg.gripper
    planner = pair_planner(cfg, Path(cfg.paths.model))
    warm_up(st["perception"])
    rows = list(csv.DictReader((Path(cfg.paths.reports) / "emulate_fidelity" / "candidates.csv").open()))
    steps = int(round(0.25 / st["cell"].dt))
    groups: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for unit in sorted({r["unit"] for r in rows}):
        draw, name, task = unit.split("/")
        meshes = Path(cfg.paths.data) / "emulate" / "meshes"
        cell, _, per, order = ranked_unit(st, spec, planner, name, task, int(draw), meshes)
        try:
            for r in (r for r in rows if r["unit"] == unit and float(r["dataset_score"]) >= 4):
                xw = Grasps.from_array(per.candidates[order[int(r["rank"])]]).moved(per.origin).array()[0]
                b = min(int(float(r["standoff"]) * 100 + 1e-6), 2)
                key = f"{b}–{b + 1} cm, gripper {r['gripper_reason'] or 'success'}"
                groups[key].append(start_state(cell, xw, float(r["palm_offset_true"]), steps))
        finally:
            cell.close()
    out = {
        "what": __doc__.splitlines()[0],
        "groups": {
            k: {
                "n": len(v),
                "penetration_mm_median": round(1000 * float(np.median([d for d, _ in v])), 2),
                "pushed_mm_median": round(1000 * float(np.median([m for _, m in v])), 2),
                "pushed_over_1mm": int(sum(m > 1e-3 for _, m in v)),
            }
            for k, v in sorted(groups.items())
        },
        "provenance": provenance(cfg, STAGE_KEYS, {"units": "the ladder's"}, "float32"),
    }
    write_json(a.out, out)
    for k, v in out["groups"].items():
        print(k, v)


if __name__ == "__main__":
    main()
