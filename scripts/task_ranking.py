"""How task-aware the planner's top 10 is, per rule, on one protocol's validation and test objects.

    python scripts/task_ranking.py --shards data/shards --model data/model/model.pt \
        --out reports/paper/learn/variants/task_ranking.json

For each object of the split, the network scores its simulated grasps; :func:`bakgrasp.learn.evaluate.
task_ranking` gives per task the share of the top 10 on suitable parts under the paper's order (ζ̂ > 0.5,
then ξ̂2) and under ζ̂ · ξ̂2, and the overlap of the tasks' top 10s.  The rule that picks the planner's
default (docs/planner.md) reads the validation split only; the test split is reported.  Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from bakgrasp.config import defaults
from bakgrasp.io import file_sha, write_json
from bakgrasp.learn.dataset import Shards
from bakgrasp.learn.evaluate import RANK_RULES, score_object, task_ranking
from bakgrasp.model import load_model, machine_info, model_space


def split_ranking(model, shards: Shards, split: str, d_scale: float, ev, min_candidates: int) -> dict:
    objects = []
    for i in shards.split(split):
        xi_hat, z_hat = score_object(model, shards, i, "cpu", d_scale)
        rows = shards.rows(i)
        objects.append(
            {
                "zeta": np.asarray(shards.zeta[rows]),
                "outcome": np.asarray(shards.outcome[rows]),
                "pred": {"network": (z_hat, xi_hat)},
            }
        )
    return {"objects": len(objects), **task_ranking(objects, ev, min_candidates)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shards", default="data/shards")
    ap.add_argument("--model", default="data/model/model.pt")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    cfg = defaults()
    model, meta = load_model(a.model)
    shards = Shards(a.shards)
    ev = SimpleNamespace(bootstrap=cfg.evaluate.bootstrap, seed=cfg.evaluate.seed)
    d_scale = model_space(meta, a.model).d_scale
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = {
        "protocol": shards.index.get("protocol"),
        "provenance": {
            "commit": commit,
            "command": " ".join(["python", *sys.argv]),
            "model_sha256": file_sha(a.model),
            "model_params_hash": meta.get("params_hash"),
            "shards_params_hash": shards.index["params_hash"],
            "machine": machine_info("cpu", "auto"),
        },
        "rules": list(RANK_RULES),
        **{s: split_ranking(model, shards, s, d_scale, ev, cfg.planner.min_candidates) for s in ("val", "test")},
    }
    val = out["val"]["suitable_top10"]
    means = {r: float(np.mean([v[r]["mean"] for v in val.values()])) for r in RANK_RULES}
    out["chosen_on_validation"] = {"mean_suitable": means, "default": max(RANK_RULES, key=lambda r: means[r])}
    write_json(Path(a.out), out)
    print(json.dumps(out["chosen_on_validation"]))


if __name__ == "__main__":
    main()
