"""Executions per second on the emulated cell, and where an execution's time goes (#31, item 4).

    python benchmarks/execution.py [--objects red_hammer mug ...] [--grasps 12] [--repeats 3]

Per EOD object (its paper variant, hidden physics drawn at seed 0) in one cell: loading the true object
cold (its convex decomposition computed into an empty cache: CoACD by default) and warm (a second cell on
the same cache: the decomposition reused by content), then ``--grasps`` seeded top-down grasps on the
object's upper surface (roll and standoff from the robot's candidate grid) executed through the whole
cell — plan, approach, close, lift, hold, score — as the study executes them.  Every Bullet step is
counted by phase and the motion planner timed (the cell's own methods, wrapped here; nothing about an
execution changes).  Per object: the median seconds per execution (fastest of ``--repeats`` passes), a
grasp's first plan (the planner caches it for the later passes), steps per execution by phase, seconds
per step outside planning, the scores, and how many executions never reached physics (a failed plan exits
before it).  The study's budget follows from these: one unit of top-10 + one BO method × 5 runs is about
100 executions.  The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections import Counter

import numpy as np

from bakgrasp.catalog import EOD
from bakgrasp.config import defaults
from bakgrasp.emulate.cell import SCORE_NAMES, Cell
from bakgrasp.emulate.eod import instance, sample_physics

PHASES = ("approach", "close", "lift", "hold")


def top_grasps(world_vertices: np.ndarray, n: int, rolls, standoffs, seed: int) -> np.ndarray:
    """``n`` top-down grasps at seeded vertices of the object's upper half (x, y, z, normal up, ψ, d)."""
    rng = np.random.default_rng(seed)
    z = world_vertices[:, 2]
    upper = world_vertices[z >= np.quantile(z, 0.5)]
    pick = upper[rng.integers(0, len(upper), size=n)]
    out = np.zeros((n, 8))
    out[:, :3] = pick
    out[:, 5] = 1.0
    out[:, 6] = rng.choice(np.asarray(rolls, dtype=float), size=n)
    out[:, 7] = rng.choice(np.asarray(standoffs, dtype=float), size=n)
    return out


class StepCounter:
    """Counts the cell's physics steps by execution phase (the cell's methods wrapped on the instance)."""

    def __init__(self, cell: Cell):
        self.counts: Counter = Counter()
        self.phase = "other"
        self.moves = 0
        self.plan_s = 0.0
        step, move, close, plan = cell._step, cell._move, cell._close, cell.planner.plan

        def timed_plan(*a, **k):
            t = time.perf_counter()
            try:
                return plan(*a, **k)
            finally:
                self.plan_s += time.perf_counter() - t

        def counted_step():
            self.counts[self.phase] += 1
            step()

        def counted_move(*a, **k):
            self.phase = ("approach", "lift", "hold")[self.moves % 3]
            self.moves += 1
            return move(*a, **k)

        def counted_close():
            self.phase = "close"
            return close()

        cell._step, cell._move, cell._close = counted_step, counted_move, counted_close
        cell.planner.plan = timed_plan

    def take(self) -> tuple[Counter, float]:
        """The steps by phase and the planning seconds since the last call."""
        out = self.counts, self.plan_s
        self.counts, self.moves, self.plan_s = Counter(), 0, 0.0
        return out


def load(cell: Cell, name: str):
    o = EOD[name]
    rec = instance(name, seed=0)
    rng = np.random.default_rng(0)
    ph = sample_physics(o, rec.vertices, rec.faces, rec.face_part, rec.part_names, rng, (0.4, 0.8), 1.0, (0.3, 0.6))
    t = time.perf_counter()
    obj = cell.load_object(name, o.category, rec.vertices, rec.faces, rec.face_part, rec.part_names, ph, rng)
    return obj, time.perf_counter() - t


def bench_object(name: str, cfg, cache: str, grasps: int, repeats: int) -> dict:
    spec, st = cfg.gripper, cfg.emulate.cell
    cold_cell = Cell(spec, st, cache, cfg.grasp.max_standoff)
    _, cold = load(cold_cell, name)
    cold_cell.close()
    cell = Cell(spec, st, cache, cfg.grasp.max_standoff)
    obj, warm = load(cell, name)
    task = EOD[name].tasks[0]
    gs = top_grasps(obj.world_vertices(), grasps, cfg.grasp.rolls, cfg.grasp.robot_standoffs, seed=len(name))
    counter = StepCounter(cell)
    passes, plans, steps, scores, planned_out = [], [], Counter(), [], 0
    for r in range(repeats):
        times, plan_times = [], []
        for g in gs:
            t = time.perf_counter()
            a = cell.execute(g, float(g[7]), task)
            times.append(time.perf_counter() - t)
            c, plan_s = counter.take()
            plan_times.append(plan_s)
            if r == 0:
                steps.update(c)
                scores.append(SCORE_NAMES[int(np.floor(a.score))])
                planned_out += int(a.plan_fraction < 1.0)
        passes.append(times)
        plans.append(plan_times)
    cell.close()
    fastest = [min(range(repeats), key=lambda r: passes[r][i]) for i in range(grasps)]  # per grasp
    per_exec = [passes[r][i] for i, r in enumerate(fastest)]
    plan_s = [plans[r][i] for i, r in enumerate(fastest)]
    n_steps = sum(steps.values())
    return {
        "load_cold_s": round(cold, 3),
        "load_warm_s": round(warm, 3),
        "executions": grasps,
        "median_s": round(statistics.median(per_exec), 4),
        "mean_s": round(statistics.fmean(per_exec), 4),
        "steps_per_execution": {ph: round(steps[ph] / grasps, 1) for ph in PHASES},
        "plan_first_s": round(statistics.fmean(plans[0]), 4),  # the first plan of a grasp (later ones cached)
        "seconds_per_step_ms": round(1000 * (sum(per_exec) - sum(plan_s)) / max(n_steps, 1), 4),
        "no_physics": planned_out,
        "scores": dict(Counter(scores)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", nargs="*", default=["red_hammer", "mug", "knife", "black_pan"])
    ap.add_argument("--grasps", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cfg = defaults()
    out = {}
    with tempfile.TemporaryDirectory(prefix="bakgrasp-bench-exec-") as cache:
        for name in args.objects:
            r = out[name] = bench_object(name, cfg, cache, args.grasps, args.repeats)
            steps = " / ".join(f"{r['steps_per_execution'][ph]:.0f}" for ph in PHASES)
            print(
                f"{name:>18}: load {r['load_cold_s']:.2f} s cold, {r['load_warm_s']:.2f} s warm; "
                f"{r['median_s']:.3f} s per execution (median), steps {steps} ({' / '.join(PHASES)}), "
                f"{r['seconds_per_step_ms']:.3f} ms per step, first plan {r['plan_first_s']:.3f} s; "
                f"{r['no_physics']} of {r['executions']} "
                f"without physics (plan failed); {r['scores']}"
            )
    total = sum(r["mean_s"] * r["executions"] for r in out.values()) / sum(r["executions"] for r in out.values())
    print(f"overall: {1 / total:.2f} executions per second (mean {total:.3f} s) on one core")
    print(json.dumps({"executions_per_second": round(1 / total, 3), "objects": out}))


if __name__ == "__main__":
    main()
