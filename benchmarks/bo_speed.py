"""Batched BO engine vs the plain per-run BoTorch loop, side by side on one subset.

    python benchmarks/bo_speed.py [--bench ackley2d] [--method se] [--runs 16] [--trials 30]

Both advance the same runs (same initial points, same kernel and acquisition); the loop is
SingleTaskGP + fit_gpytorch_mll + optimize_acqf, one run after the other. "Seconds per trial" is the
time to advance all runs by one trial. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from bakgrasp.bo.domains import BoxDomain
from bakgrasp.bo.engine import BatchedBO, BOSettings, Member
from bakgrasp.bo.functions import get, phi_spread
from bakgrasp.bo.kernels import PhiAugment
from bakgrasp.bo.reference import reference_run
from bakgrasp.config import defaults


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", default="ackley2d")
    ap.add_argument("--method", default="se")
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.set_default_dtype(torch.float64)
    bench = get(a.bench)
    lo, hi = phi_spread(bench)
    tr = PhiAugment(bench.phi, bench.bounds, lo, hi)

    def objective(u):
        return -bench(tr.to_domain(u))

    settings = BOSettings.of(defaults().bo, trials=a.trials)
    members = [Member(a.method, r, a.seed) for r in range(a.runs)]
    t0 = time.perf_counter()
    batched = BatchedBO(objective, BoxDomain(bench.dim), tr, members, settings).run()
    tb = time.perf_counter() - t0
    t0 = time.perf_counter()
    loop = [reference_run(objective, BoxDomain(bench.dim), tr, m, settings) for m in members]
    tl = time.perf_counter() - t0
    steps = a.trials - settings.n_init
    reg_b = float((-batched.best_so_far()[:, -1]).mean()) - bench.optimum
    reg_l = float(torch.stack([(-r.best_so_far()[0, -1]) for r in loop]).mean()) - bench.optimum
    out = {
        "bench": a.bench,
        "method": a.method,
        "runs": a.runs,
        "trials": a.trials,
        "seconds_batched": tb,
        "seconds_loop": tl,
        "seconds_per_trial_batched": tb / steps,
        "seconds_per_trial_loop": tl / steps,
        "speedup": tl / tb,
        "final_regret_batched": reg_b,
        "final_regret_loop": reg_l,
    }
    out["summary"] = (
        f"{a.bench} / {a.method}, {a.runs} runs × {a.trials} trials: batched engine "
        f"{tb / steps:.2f} s vs per-run BoTorch loop {tl / steps:.2f} s per trial ({tl / tb:.0f}×); "
        f"final regret {reg_b:.2f} vs {reg_l:.2f}"
    )
    print(f"{a.bench} / {a.method}: {a.runs} runs x {a.trials} trials")
    print(
        f"batched engine   {tb:8.2f} s  ({tb / steps * 1e3:7.1f} ms per trial for all runs)  final regret {reg_b:.3f}"
    )
    print(
        f"per-run BoTorch  {tl:8.2f} s  ({tl / steps * 1e3:7.1f} ms per trial for all runs)  final regret {reg_l:.3f}"
    )
    print(f"speedup          {tl / tb:8.1f}x")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
