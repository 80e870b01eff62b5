"""How well each benchmark's φ informs its cost f — declared before any BO run on a new benchmark (#33).

    python scripts/bo_proxies.py [--points 4096] [--out reports/declared/bo_proxies.json]

Over a scrambled Sobol sample of the domain (seed 0), for every registered benchmark with its exact φ: the
Spearman and Pearson correlation of the cost φ implies (``cost_from_phi(φ(x))``: the simulator's cost) with f;
the share of φ's best 5 % of points among f's best 5 % (chance: 0.05); and the regret f − f* of the point φ
ranks best, beside the median regret of a sample point (what a random guess gives).  On the paper's
benchmarks f is a function of φ (correlation 1: φ is sufficient); on the low-fidelity Branins it is not.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import torch
from scipy import stats
from torch.quasirandom import SobolEngine

from bakgrasp.bo.functions import NAMES, get
from bakgrasp.io import write_json


def measure(name: str, points: int) -> dict:
    b = get(name)
    u = SobolEngine(b.dim, scramble=True, seed=0).draw(points, dtype=torch.float64)
    x = b.bounds[0] + u * (b.bounds[1] - b.bounds[0])
    f, g = b(x), b.cost_from_phi(b.phi(x))
    k = max(points // 20, 1)
    top = set(torch.argsort(f)[:k].tolist()) & set(torch.argsort(g)[:k].tolist())
    return {
        "spearman": float(stats.spearmanr(g.numpy(), f.numpy())[0]),
        "pearson": float(stats.pearsonr(g.numpy(), f.numpy())[0]),
        "top5_overlap": len(top) / k,
        "regret_of_phi_best": float(f[torch.argmin(g)] - b.optimum),
        "regret_median_point": float((f - b.optimum).median()),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=4096)
    ap.add_argument("--out", default="reports/declared/bo_proxies.json")
    a = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = {
        "points": a.points,
        "benchmarks": {n: measure(n, a.points) for n in NAMES},
        "provenance": {"commit": commit, "command": f"python scripts/bo_proxies.py --points {a.points}"},
    }
    write_json(Path(a.out), out)
    for n, v in out["benchmarks"].items():
        print(f"{n:14s} spearman {v['spearman']:.3f}  top-5 % overlap {v['top5_overlap']:.2f}")


if __name__ == "__main__":
    main()
