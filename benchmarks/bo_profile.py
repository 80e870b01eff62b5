"""Where the converged engine's time goes: BoTorch's batched L-BFGS-B driver against bakgrasp's, side by side.

    python benchmarks/bo_profile.py [--bench ackley10d] [--runs 40] [--trials 12]

The suite's shape (``--runs`` runs × the seven methods, ``bo.engine=converged``) for ``--trials`` trials,
twice: with the L-BFGS-B problems driven by BoTorch's ``fmin_l_bfgs_b_batched`` (which walks every problem
each step, finished or not) and by :func:`bakgrasp.bo.lbfgsb.minimize_batched` (the unfinished ones only;
the same result bit for bit).  Per trial: the GP fit, the acquisition, and within each the time spent in
the batched evaluations (the rest is the driver and SciPy's ``setulb``).  Then ``torch.profiler`` on one
trial with bakgrasp's driver: the torch operators that take the most CPU time.  Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch
from botorch.optim.batched_lbfgs_b import fmin_l_bfgs_b_batched
from torch.profiler import ProfilerActivity, profile

import bakgrasp.bo.fused as fused
from bakgrasp.bo.engine import BOSettings, float64_default
from bakgrasp.bo.lbfgsb import minimize_batched
from bakgrasp.config import defaults
from bakgrasp.pipeline.bo_bench import run_benchmark


def botorch_driver(fun, x0, bounds, **kw):
    """BoTorch's driver behind minimize_batched's signature."""
    xs, _, res = fmin_l_bfgs_b_batched(fun, x0, bounds=bounds, pass_batch_indices=True, **kw)
    return np.asarray(xs), np.array([r["nit"] for r in res])


def timed(driver, clock: dict):
    """``driver`` with its wall time and its evaluations' wall time and count added to ``clock``, under the
    part its caller is (``fused.fit_converged``: fit; ``fused.refine_converged``: acquisition)."""

    def run(fun, x0, bounds, **kw):
        part = {"fit_converged": "fit", "refine_converged": "acq"}[sys._getframe(1).f_code.co_name]

        def f(x, batch_indices):
            t = time.perf_counter()
            out = fun(x, batch_indices)
            clock[f"{part}_evals_s"] += time.perf_counter() - t
            clock[f"{part}_evals"] += 1
            return out

        t = time.perf_counter()
        out = driver(f, x0, bounds, **kw)
        clock[f"{part}_s"] += time.perf_counter() - t
        return out

    return run


def measure(driver, bench: str, runs: int, trials: int) -> dict:
    clock = {k: 0.0 for k in ("fit_s", "fit_evals_s", "fit_evals", "acq_s", "acq_evals_s", "acq_evals")}
    fused.minimize_batched = timed(driver, clock)
    try:
        s = BOSettings.of(defaults().bo, trials=trials, engine="converged")
        t0 = time.perf_counter()
        res = run_benchmark(bench, list(defaults().bo.methods), runs, s, 0)
        total = time.perf_counter() - t0
    finally:
        fused.minimize_batched = minimize_batched
    steps = trials - s.n_init
    out = {k: v / steps for k, v in clock.items()}
    out["seconds_per_trial"] = res["seconds_per_trial"]
    out["total_s"] = total
    out["final"] = {m: float(c[:, -1].mean()) for m, c in res["curves"].items()}
    return out


def top_ops(bench: str, runs: int) -> list[dict]:
    """torch.profiler over a 3-trial run (two proposals): the ten operators with the most self CPU time."""
    s = BOSettings.of(defaults().bo, trials=3, engine="converged")
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        run_benchmark(bench, list(defaults().bo.methods), runs, s, 0)
    rows = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)[:10]
    return [{"op": e.key, "calls": e.count, "self_cpu_s": e.self_cpu_time_total / 1e6} for e in rows]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", default="ackley10d")
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--trials", type=int, default=12)
    a = ap.parse_args()
    with float64_default():
        drivers = {"botorch": measure(botorch_driver, a.bench, a.runs, a.trials)}
        drivers["bakgrasp"] = measure(minimize_batched, a.bench, a.runs, a.trials)
        ops = top_ops(a.bench, a.runs)
    same = drivers["botorch"]["final"] == drivers["bakgrasp"]["final"]
    for k, d in drivers.items():
        print(
            f"{k:8s} driver: {d['seconds_per_trial']:.2f} s per trial — fit {d['fit_s']:.2f} s "
            f"({d['fit_evals']:.0f} evaluations, {d['fit_evals_s']:.2f} s), acquisition {d['acq_s']:.2f} s "
            f"({d['acq_evals']:.0f} evaluations, {d['acq_evals_s']:.2f} s)"
        )
    for o in ops:
        print(f"  {o['op']:40s} {o['calls']:8d} calls {o['self_cpu_s']:7.2f} s")
    b, g = drivers["botorch"], drivers["bakgrasp"]
    out = {
        "bench": a.bench,
        "runs": a.runs,
        "methods": len(defaults().bo.methods),
        "trials": a.trials,
        "drivers": {k: {kk: vv for kk, vv in v.items() if kk != "final"} for k, v in drivers.items()},
        "same_result": same,
        "speedup": b["seconds_per_trial"] / g["seconds_per_trial"],
        "top_ops": ops,
        "summary": (
            f"{a.bench}, {a.runs} runs × {len(defaults().bo.methods)} methods, converged engine: "
            f"{b['seconds_per_trial']:.2f} s per trial with BoTorch's L-BFGS-B driver, "
            f"{g['seconds_per_trial']:.2f} s with bakgrasp's (same result: {same}); acquisition "
            f"{g['acq_s']:.2f} s ({g['acq_evals']:.0f} evaluations, {g['acq_evals_s']:.2f} s in them), fit "
            f"{g['fit_s']:.2f} s"
        ),
    }
    print(out["summary"])
    print(json.dumps(out))


if __name__ == "__main__":
    torch.set_default_dtype(torch.float64)
    main()
