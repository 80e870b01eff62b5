"""Top-10's success by rank on a folder of emulate units (#31's goal on the rank paradox).

The goal: "measured on dev draws, top-10's rank trend is flat or decreasing (rank 1 no worse than rank 10,
by interval)".  The rule, declared in this file's first commit before it was run on any units:

* per unit, the share of top-10's runs whose execution at rank r scored 4 (r = 1 … 10 in the executed
  order: candidates the planner rejects are skipped, as the paper's robot skipped them); a run whose
  candidates ran out before rank r (fewer than 10 executions) does not count at rank r, and a unit none
  of whose runs reached rank r is left out of rank r's interval (added before the report units were read:
  one of the rerun's 272 units has runs of 9);
* the per-unit difference rank 1 − rank 10, its pair-clustered bootstrap 95 % interval (the pairs with
  replacement, then their units; :func:`bakgrasp.emulate.clustered.cluster_bootstrap`);
* **the goal holds unless that interval lies wholly below 0** (rank 1 worse than rank 10);
* beside it: P(score 4) per rank with the same intervals, and the logistic slope of success on the rank's
  fraction (0 the first, 0.9 the tenth), cluster-robust by pair (:func:`bakgrasp.emulate.ladder.rank_trend`).

    python scripts/topk_ranks.py data/emulate_sizing/pairs reports/emulate_study/topk_ranks.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from bakgrasp.config import defaults  # noqa: E402
from bakgrasp.emulate.clustered import cluster_bootstrap  # noqa: E402
from bakgrasp.emulate.ladder import rank_trend  # noqa: E402
from bakgrasp.io import read_json, write_json  # noqa: E402
from bakgrasp.pipeline.stage import provenance  # noqa: E402

RULE = "the goal holds unless the pair-clustered 95 % interval of P4(rank 1) - P4(rank 10) lies wholly below 0"


def load_units(folder: Path) -> tuple[dict[str, list[list[float]]], list[str]]:
    """({"draw/object/task": top-10's runs, each its scores in rank order}, the units' params hashes) of
    every unit file under ``folder``."""
    out, hashes = {}, set()
    for f in sorted(folder.glob("*/*.json")):
        r = read_json(f)
        out[f"{r['draw']}/{r['object']}/{r['task']}"] = r["topk"]
        hashes.add(str(r.get("params_hash")))
    if not out:
        raise SystemExit(f"topk_ranks: no unit files under {folder}")
    return out, sorted(hashes)


def per_rank_share(runs: list[list[float]], k: int = 10) -> np.ndarray:
    """[k] the share of ``runs`` whose execution at rank r scored 4, over the runs that reached rank r (NaN
    where none did)."""
    four = np.full((len(runs), k), np.nan)
    for i, run in enumerate(runs):
        s = np.floor(np.asarray(run[:k], dtype=float))
        four[i, : len(s)] = s >= 4
    reached = (~np.isnan(four)).sum(axis=0)
    with np.errstate(invalid="ignore"):
        return np.where(reached > 0, np.nansum(four, axis=0) / np.maximum(reached, 1), np.nan)


def _bootstrap_present(x: np.ndarray, pairs: list[str]) -> tuple[float, list[float], int]:
    """:func:`cluster_bootstrap` over the units where ``x`` is defined, and how many they are."""
    keep = ~np.isnan(x)
    return (*cluster_bootstrap(x[keep], [p for p, k in zip(pairs, keep) if k]), int(keep.sum()))


def ranks(units: dict[str, list[list[float]]]) -> dict:
    keys = sorted(units)
    pairs = [k.split("/", 1)[1] for k in keys]
    four = np.stack([per_rank_share(units[k]) for k in keys])  # [units, 10], NaN where no run reached the rank
    per_rank = []
    for r in range(four.shape[1]):
        mean, ci, n = _bootstrap_present(four[:, r], pairs)
        per_rank.append({"rank": r + 1, "units": n, "p_score4": round(mean, 4), "ci95": [round(v, 4) for v in ci]})
    diff, ci, _ = _bootstrap_present(four[:, 0] - four[:, -1], pairs)
    runs = np.asarray([len(units[k]) for k in keys])
    execs = [(np.floor(s) >= 4, r) for k, p in zip(keys, pairs) for run in units[k] for r, s in enumerate(run)]
    groups = np.array([p for k, p in zip(keys, pairs) for run in units[k] for _ in run])
    trend = rank_trend(np.array([e for e, _ in execs]), np.array([r / 10 for _, r in execs]), groups)
    return {
        "units": len(keys),
        "pairs": len(set(pairs)),
        "runs_per_unit": sorted(set(runs.tolist())),
        "per_rank": per_rank,
        "rank1_minus_rank10": {"diff": round(diff, 4), "ci95": [round(v, 4) for v in ci]},
        "trend": trend,
        "rule": RULE,
        "goal_holds": not ci[1] < 0,
    }


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    folder, out = Path(argv[0]), Path(argv[1])
    units, hashes = load_units(folder)
    seeds = {"draws": sorted({int(k.split("/")[0]) for k in units}), "units_params_hash": hashes}
    res = {"folder": str(folder), **ranks(units), "provenance": provenance(defaults(), (), seeds, "float64")}
    write_json(out, res)
    d = res["rank1_minus_rank10"]
    print(
        f"top-10 by rank over {res['units']} units: P(4) "
        + ", ".join(f"{r['rank']}: {100 * r['p_score4']:.0f} %" for r in res["per_rank"])
        + f"; rank 1 - rank 10 {100 * d['diff']:+.1f} [{100 * d['ci95'][0]:+.1f}, {100 * d['ci95'][1]:+.1f}] points;"
        f" goal {'holds' if res['goal_holds'] else 'does not hold'}"
    )
    print(json.dumps({k: res[k] for k in ("rank1_minus_rank10", "trend", "goal_holds")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
