"""BO engine speed, like for like, in one run.

    python benchmarks/bo_speed.py [--bench ackley10d] [--runs 40] [--trials 30] [--loop-runs 8] [--loop-trials 30]

1. **The suite's shape**: ``--runs`` runs × the seven methods on ``--bench``, advanced by the converged engine
   (``bo.engine=converged``: :mod:`bakgrasp.bo.fused`) and by the fast one (``bo.engine=fast``
   (Adam steps, the shortcut): seconds per trial (all members advanced by one trial) and the final regret.
2. **Against the loop**: ``--loop-runs`` runs of k_SE advanced by the converged engine and by the plain per-run
   BoTorch loop at the same settings (:mod:`bakgrasp.bo.reference`: the same fit, warm start, acquisition
   optimiser and starts): seconds per trial, and the mean regret at trials 25/50/100 (those within
   ``--loop-trials``, and the last) with its 95 % t-interval over the runs.

Goals (#33): converged ≤ 2× the fast engine's time per trial (part 1), ≥ 10× faster than the loop (part 2).
Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from scipy import stats

from bakgrasp.bo.engine import BatchedBO, BOSettings, Member
from bakgrasp.bo.functions import box_problem
from bakgrasp.bo.reference import reference_run
from bakgrasp.config import defaults
from bakgrasp.pipeline.bo_bench import run_benchmark

CHECKPOINTS = (25, 50, 100)


def engine_settings(engine: str, trials: int) -> BOSettings:
    return BOSettings.of(defaults().bo, trials=trials, engine=engine)


def suite_shape(bench: str, runs: int, trials: int, seed: int) -> dict:
    """Part 1: seconds per trial and final mean regret of both engines on runs × the seven methods."""
    out = {}
    methods = list(defaults().bo.methods)
    for engine in ("fast", "converged"):
        r = run_benchmark(bench, methods, runs, engine_settings(engine, trials), seed)
        final = np.concatenate([c[:, -1] for c in r["curves"].values()])
        out[engine] = {"seconds_per_trial": r["seconds_per_trial"], "final_regret_mean": float(final.mean())}
        print(f"{engine:9s} engine: {runs} runs x {len(methods)} methods: {r['seconds_per_trial']:.2f} s per trial")
    return out


def regret_at(curves: np.ndarray, trials: int) -> dict:
    """Mean regret [runs, trials] at each checkpoint within ``trials``, with its 95 % t-interval."""
    out = {}
    for t in sorted({*(c for c in CHECKPOINTS if c <= trials), trials}):
        x = curves[:, t - 1]
        half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else float("nan")
        out[str(t)] = {"mean": float(x.mean()), "ci95": [float(x.mean() - half), float(x.mean() + half)]}
    return out


def against_loop(bench_name: str, runs: int, trials: int, seed: int) -> dict:
    """Part 2: the converged engine and the per-run loop on the same k_SE runs."""
    objective, domain, tr, bench = box_problem(bench_name)
    optimum = bench.optimum
    s = engine_settings("converged", trials)
    members = [Member("se", r, seed) for r in range(runs)]
    t0 = time.perf_counter()
    batched = BatchedBO(objective, domain, tr, members, s).run()
    tb = time.perf_counter() - t0
    t0 = time.perf_counter()
    loop = [reference_run(objective, domain, tr, m, s) for m in members]
    tl = time.perf_counter() - t0
    steps = trials - s.n_init
    regret_b = (-batched.best_so_far()).numpy() - optimum
    regret_l = np.concatenate([(-r.best_so_far()).numpy() for r in loop]) - optimum
    print(f"k_SE, {runs} runs: converged engine {tb / steps:.2f} s vs per-run loop {tl / steps:.2f} s per trial")
    return {
        "seconds_per_trial_converged": tb / steps,
        "seconds_per_trial_loop": tl / steps,
        "regret_converged": regret_at(regret_b, trials),
        "regret_loop": regret_at(regret_l, trials),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", default="ackley10d")
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--loop-runs", type=int, default=8)
    ap.add_argument("--loop-trials", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.set_default_dtype(torch.float64)
    shape = suite_shape(a.bench, a.runs, a.trials, a.seed)
    loop = against_loop(a.bench, a.loop_runs, a.loop_trials, a.seed)
    fast, conv = shape["fast"]["seconds_per_trial"], shape["converged"]["seconds_per_trial"]
    out = {
        "bench": a.bench,
        "runs": a.runs,
        "methods": len(defaults().bo.methods),
        "trials": a.trials,
        "seconds_per_trial_converged": conv,
        "seconds_per_trial_fast": fast,
        "converged_over_fast": conv / fast,
        "final_regret": {k: v["final_regret_mean"] for k, v in shape.items()},
        "loop": {"runs": a.loop_runs, "trials": a.loop_trials, "method": "se", **loop},
        "seconds_per_trial_loop": loop["seconds_per_trial_loop"],
        "loop_over_converged": loop["seconds_per_trial_loop"] / loop["seconds_per_trial_converged"],
        "goal_converged_over_fast": 2.0,
        "goal_loop_over_converged": 10.0,
    }
    last = str(max(int(k) for k in loop["regret_loop"]))
    out["summary"] = (
        f"{a.bench}, {a.runs} runs × {out['methods']} methods: converged engine {conv:.2f} s per trial vs fast "
        f"{fast:.2f} s ({conv / fast:.1f}×, goal ≤ 2); k_SE, {a.loop_runs} runs: per-run BoTorch loop at the same "
        f"settings {loop['seconds_per_trial_loop']:.2f} s vs converged {loop['seconds_per_trial_converged']:.2f} s "
        f"({out['loop_over_converged']:.1f}×, goal ≥ 10); regret at trial {last}: converged "
        f"{loop['regret_converged'][last]['mean']:.2f} vs loop {loop['regret_loop'][last]['mean']:.2f} "
        f"{[round(v, 2) for v in loop['regret_loop'][last]['ci95']]}"
    )
    print(out["summary"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
