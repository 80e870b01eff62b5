"""maxF1 and average precision under bootstrap weights: the evaluation's ``Ranked`` (one sort, weighted cumulative
sums per resample) against scikit-learn's ``precision_recall_curve`` + ``average_precision_score`` with
``sample_weight`` (a sort per resample). The same numbers either way (checked here and in the tests).

    python benchmarks/ranked_metrics.py [--grasps N] [--resamples R] [--repeats K]

Prints a line per method and, last, one line of JSON. The evaluate stage bootstraps every task and the pooled
set with ``evaluate.bootstrap`` resamples (1,000 on the paper profile, 409,500 pooled test grasps).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from sklearn.metrics import average_precision_score, precision_recall_curve

from bakgrasp.learn.baselines import Ranked


def sklearn_metrics(y: np.ndarray, s: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    p, r, _ = precision_recall_curve(y, s, sample_weight=w)
    f = np.where(p + r > 0, 2 * p * r / np.maximum(p + r, 1e-300), 0.0)
    return float(f.max()), float(average_precision_score(y, s, sample_weight=w))


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grasps", type=int, default=409_500)
    ap.add_argument("--resamples", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, a.grasps)
    s = np.round(y * 0.3 + rng.random(a.grasps), 3)  # ties, as float32 network scores have
    objects = rng.integers(0, 91, a.grasps)
    weights = [rng.multinomial(91, np.full(91, 1 / 91))[objects].astype(np.float64) for _ in range(a.resamples)]
    ranked = Ranked(y, s)
    ours = [ranked.metrics(w) for w in weights]
    theirs = [sklearn_metrics(y, s, w) for w in weights]
    worst = max(abs(o - t) for pair in zip(ours, theirs) for o, t in zip(*pair))
    t_ours = (
        best_of(
            lambda: [Ranked(y, s).metrics(w) if i == 0 else ranked.metrics(w) for i, w in enumerate(weights)], a.repeats
        )
        / a.resamples
    )
    t_sk = best_of(lambda: [sklearn_metrics(y, s, w) for w in weights], a.repeats) / a.resamples
    print(
        f"grasps {a.grasps:,}, resamples {a.resamples}, best of {a.repeats}; "
        f"{platform.processor() or platform.machine()}"
    )
    print(f"Ranked (one sort)             {t_ours * 1e3:8.1f} ms per resample")
    print(f"scikit-learn sample_weight    {t_sk * 1e3:8.1f} ms per resample")
    print(f"largest difference in maxF1/AP {worst:.2e}")
    print(
        json.dumps(
            {
                "grasps": a.grasps,
                "resamples": a.resamples,
                "ranked_ms_per_resample": round(t_ours * 1e3, 2),
                "sklearn_ms_per_resample": round(t_sk * 1e3, 2),
                "speedup": round(t_sk / t_ours, 2),
                "max_abs_difference": worst,
                "summary": f"{a.grasps:,} grasps: Ranked {t_ours * 1e3:.0f} ms per bootstrap resample, "
                f"scikit-learn with sample_weight {t_sk * 1e3:.0f} ms ({t_sk / t_ours:.1f}×)",
            }
        )
    )


if __name__ == "__main__":
    main()
