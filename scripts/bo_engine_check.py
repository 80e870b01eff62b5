"""Does the converged engine reach the regret of the plain per-run BoTorch loop? (#33)

    python scripts/bo_engine_check.py [--benches ackley2d,ackley2d_far,ackley10d,rastrigin10d] [--runs 8]
        [--trials 100] [--method se] [--seed 0] [--workers 2] [--out reports/paper/bo_engine_check.json]

For each benchmark, ``--runs`` runs of ``--method`` advanced by the batched converged engine
(``bo.engine=converged``, all runs in one batch) and, run by run, by the per-run BoTorch loop at the same
settings (:func:`bakgrasp.bo.reference.reference_run`: ``fit_gpytorch_mll``, ``LogExpectedImprovement``,
``optimize_acqf`` from the engine's starts, the same member generators).  The runs are spread over
``--workers`` processes; this is not a timing (``benchmarks/bo_speed.py`` is).

The rule, stated before the run: at each checkpoint t of 25, 50 and 100, the converged engine's mean regret
lies inside the loop's 95 % Student-t interval over its runs.  The goal holds when it does at every
checkpoint of every benchmark.  Welch's t-test p per checkpoint is reported beside it (descriptive).
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from bakgrasp.bo.engine import BatchedBO, BOSettings, Member, float64_default
from bakgrasp.bo.functions import box_problem, get
from bakgrasp.bo.reference import reference_run
from bakgrasp.config import defaults
from bakgrasp.io import write_json
from bakgrasp.parallel import LocalExecutor, run_map

CHECKPOINTS = (25, 50, 100)


@dataclass(frozen=True)
class Unit:
    bench: str
    method: str
    runs: tuple[int, ...]  # the engine: all runs in one batch; the loop: one run
    trials: int
    seed: int
    loop: bool


def run(u: Unit) -> np.ndarray:
    """Regret curves [runs, trials] of one unit."""
    with float64_default():
        objective, domain, tr, bench = box_problem(u.bench)
        s = BOSettings.of(defaults().bo, trials=u.trials, engine="converged")
        members = [Member(u.method, r, u.seed) for r in u.runs]
        if u.loop:
            res = [reference_run(objective, domain, tr, m, s) for m in members]
            best = np.concatenate([(-r.best_so_far()).numpy() for r in res])
        else:
            best = (-BatchedBO(objective, domain, tr, members, s).run().best_so_far()).numpy()
        return best - bench.optimum


def interval(x: np.ndarray) -> tuple[float, float, float]:
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return float(x.mean()), float(x.mean() - half), float(x.mean() + half)


def judge(engine: np.ndarray, loop: np.ndarray, trials: int) -> dict:
    out = {}
    for t in [c for c in CHECKPOINTS if c <= trials]:
        e, (m, lo, hi) = engine[:, t - 1], interval(loop[:, t - 1])
        out[str(t)] = {
            "converged": interval(e),
            "loop": (m, lo, hi),
            "inside": bool(lo <= e.mean() <= hi),
            "welch_p": float(stats.ttest_ind(e, loop[:, t - 1], equal_var=False).pvalue),
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--benches", default="ackley2d,ackley2d_far,ackley10d,rastrigin10d")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--method", default="se")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="reports/paper/bo_engine_check.json")
    a = ap.parse_args()
    benches = a.benches.split(",")
    units = [Unit(b, a.method, tuple(range(a.runs)), a.trials, a.seed, False) for b in benches]
    units += [Unit(b, a.method, (r,), a.trials, a.seed, True) for b in benches for r in range(a.runs)]
    order = sorted(range(len(units)), key=lambda i: (-get(units[i].bench).dim, units[i].loop))
    done = run_map(LocalExecutor(a.workers), run, [units[i] for i in order], desc="engine check", unit="unit")
    curves = {order[k]: c for k, c in enumerate(done)}
    result = {}
    for b in benches:
        engine = next(curves[i] for i, u in enumerate(units) if u.bench == b and not u.loop)
        loop = np.concatenate([curves[i] for i, u in enumerate(units) if u.bench == b and u.loop])
        result[b] = judge(engine, loop, a.trials)
        print(b, {t: (round(v["converged"][0], 3), [round(x, 3) for x in v["loop"]]) for t, v in result[b].items()})
    holds = all(v["inside"] for r in result.values() for v in r.values())
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = {
        "method": a.method,
        "runs": a.runs,
        "trials": a.trials,
        "rule": "converged mean regret inside the loop's 95 % t-interval at trials 25/50/100, every benchmark",
        "goal_holds": holds,
        "benchmarks": result,
        "provenance": {"commit": commit, "command": shlex.join(["python", *sys.argv]), "seeds": {"seed": a.seed}},
    }
    write_json(Path(a.out), out)
    print(f"goal holds: {holds}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
