"""Grasp simulation throughput: the 4,500-grasp grid on a few quick-profile objects, in one process.

    python benchmarks/sim_throughput.py [--objects 6] [--physics-grasps 45]

Fast path: exact kinematic approach + closing (prism sweeps) + pad-ray contact patches + metrics ξ1–ξ3 + task labels
(everything the stage
does per object). Reference: the physics-stepping closing on a subset of the same grasps. Objects come
from the procedural library (generated here, no ingest needed). Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from bakgrasp import catalog
from bakgrasp.config import defaults
from bakgrasp.grasp import grid, sample_surface
from bakgrasp.objects.ingest import procedural_record
from bakgrasp.sim.physics import close_physics
from bakgrasp.sim.simulate import simulate_object
from bakgrasp.sim.world import SimWorld


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", type=int, default=6)
    ap.add_argument("--physics-grasps", type=int, default=45, help="grasps per object for the reference path")
    a = ap.parse_args()
    torch.set_num_threads(1)
    cats = [catalog.CATEGORY_NAMES[(k * 5) % 13] for k in range(a.objects)]
    recs = [procedural_record(c, 0) for c in cats]
    cfg = defaults()
    world, spec, st, space = SimWorld(), cfg.gripper, cfg.sim, cfg.grasp
    t0 = time.perf_counter()
    grasps = 0
    for rec in recs:
        grasps += len(simulate_object(rec, spec, st, space, world)["x"])
    fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = 0
    for rec in recs:
        pts, nrm, _ = sample_surface(rec.mesh, space.points, seed=rec.seed)
        g = grid(space, pts, nrm).array()[:: max(1, 4500 // a.physics_grasps)][: a.physics_grasps]
        world.load_object(rec.vertices, rec.faces)
        close_physics(world, spec, g, float(np.linalg.norm(rec.vertices, axis=1).max()))
        world.clear_object()
        ref += len(g)
    phys = time.perf_counter() - t0
    out = {
        "objects": len(recs),
        "categories": cats,
        "grasps": grasps,
        "seconds": fast,
        "grasps_per_s_per_core": grasps / fast,
        "physics_grasps": ref,
        "physics_grasps_per_s_per_core": ref / phys,
        "fast_over_physics": (grasps / fast) / (ref / phys),
    }
    out["summary"] = (
        f"simulation fast path, one process, {len(recs)} objects × 4,500 grasps: {grasps / fast:,.0f} "
        f"grasps/s per core; physics reference {ref / phys:,.0f} grasps/s"
    )
    print(
        f"fast path (exact sweeps + metrics + labels): {grasps} grasps on {len(recs)} objects in {fast:.2f} s "
        f"= {grasps / fast:,.0f} grasps/s on one core"
    )
    print(f"physics reference (motorised fingers): {ref} grasps in {phys:.2f} s = {ref / phys:,.1f} grasps/s")
    print(f"fast / physics: {out['fast_over_physics']:,.0f}x")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
