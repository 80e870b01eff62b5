"""Executions per second on the emulated cell, and where an execution's time goes (#31, item 4).

    python benchmarks/execution.py [--objects red_hammer mug ...] [--grasps 12] [--repeats 3]

Per EOD object (its paper variant, hidden physics drawn at seed 0) in one cell: loading the true object
cold (its convex decomposition computed into an empty cache: CoACD by default) and warm (a second cell on
the same cache: the decomposition reused by content), then ``--grasps`` seeded top-down grasps on the
object's upper surface (roll and standoff from the robot's candidate grid) executed through the whole
cell — plan, approach, close, lift, hold, score — as the study executes them.  Every Bullet step is
counted by phase and the motion planner timed (the cell's own methods, wrapped here; nothing about an
execution changes).  Per object: how many executions reached physics (a failed plan exits before it, in
milliseconds), their median seconds (fastest of ``--repeats`` passes) and steps by phase, milliseconds
per step, a grasp's first plan (the planner caches it for the later passes) and the scores.  The study's
budget follows from these: one unit of top-10 + one BO method × 5 runs is about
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
from bakgrasp.grasp import Grasps

PHASES = ("approach", "close", "lift", "hold")


def top_grasps(world_vertices: np.ndarray, n: int, rolls, standoffs, seed: int) -> Grasps:
    """``n`` top-down grasps at seeded vertices of the object's upper half (normal up, ψ and d drawn)."""
    rng = np.random.default_rng(seed)
    z = world_vertices[:, 2]
    upper = world_vertices[z >= np.quantile(z, 0.5)]
    return Grasps(
        point=upper[rng.integers(0, len(upper), size=n)],
        normal=np.tile([0.0, 0.0, 1.0], (n, 1)),
        roll=rng.choice(np.asarray(rolls, dtype=float), size=n),
        standoff=rng.choice(np.asarray(standoffs, dtype=float), size=n),
    )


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
    passes, plans, steps, scores, physical = [], [], Counter(), [], []
    for r in range(repeats):
        times, plan_times = [], []
        for i in range(len(gs)):
            t = time.perf_counter()
            a = cell.execute(gs[i].array()[0], float(gs.standoff[i]), task)
            times.append(time.perf_counter() - t)
            c, plan_s = counter.take()
            plan_times.append(plan_s)
            if r == 0:
                scores.append(SCORE_NAMES[int(np.floor(a.score))])
                if a.plan_fraction >= 1.0:  # a failed plan exits before any physics
                    physical.append(i)
                    steps.update(c)
        passes.append(times)
        plans.append(plan_times)
    cell.close()
    fastest = [min(p[i] for p in passes) for i in range(grasps)]  # per grasp, the fastest of the repeats
    run = [fastest[i] for i in physical]
    n = max(len(physical), 1)
    return {
        "load_cold_s": round(cold, 3),
        "load_warm_s": round(warm, 3),
        "executions": grasps,
        "physical": len(physical),
        "physical_median_s": round(statistics.median(run), 4) if run else None,
        "physical_mean_s": round(statistics.fmean(run), 4) if run else None,
        "plan_failed_mean_s": round(statistics.fmean([fastest[i] for i in range(grasps) if i not in physical]), 5)
        if len(physical) < grasps
        else None,
        "steps_per_physical": {ph: round(steps[ph] / n, 1) for ph in PHASES},
        "ms_per_step": round(1000 * sum(run) / max(sum(steps.values()), 1), 4),
        "plan_first_s": round(statistics.fmean(plans[0]), 4),  # a grasp's first plan (later ones cached)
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
            steps = " / ".join(f"{r['steps_per_physical'][ph]:.0f}" for ph in PHASES)
            took = f"{r['physical_median_s']:.3f} s" if r["physical"] else "-"
            print(
                f"{name:>18}: load {r['load_cold_s']:.2f} s cold, {r['load_warm_s']:.2f} s warm; "
                f"{r['physical']} of {r['executions']} reached physics: {took} each (median), steps {steps} "
                f"({' / '.join(PHASES)}), {r['ms_per_step']:.3f} ms per step; first plan {r['plan_first_s']:.3f} s; "
                f"{r['scores']}"
            )
    runs = [r for r in out.values() if r["physical"]]
    mean = sum(r["physical_mean_s"] * r["physical"] for r in runs) / max(sum(r["physical"] for r in runs), 1)
    print(f"overall: {1 / mean:.2f} physical executions per second (mean {mean:.3f} s) on one core")
    steps = sum(sum(r["steps_per_physical"].values()) * r["physical"] for r in runs) / max(
        sum(r["physical"] for r in runs), 1
    )
    cold = statistics.fmean(r["load_cold_s"] for r in out.values())
    summary = (
        f"{1 / mean:.2f} executions per second on one core ({mean:.3f} s, {steps:.0f} Bullet steps each; "
        f"{len(out)} EOD objects); the true object's load {cold:.1f} s cold (decomposition), "
        f"{max(r['load_warm_s'] for r in out.values()):.2f} s warm"
    )
    print(json.dumps({"summary": summary, "physical_executions_per_second": round(1 / mean, 3), "objects": out}))


if __name__ == "__main__":
    main()
