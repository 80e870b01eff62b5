"""TOG-CNN throughput: scoring every grasp × task of a few objects, encode-once vs a naive per-pair network.

    python benchmarks/cnn_throughput.py [--objects 4] [--naive-pairs 96] [--model data/model/model.pt]

Encode-once (``TOGCNN.score``, bf16 where the CPU has bf16 instructions, the fastest of 5 passes): the
voxel encoder once per object, the grasp trunk once per grasp, the task head per (grasp, task) pair.  Naive: the full
network (encoder included) for every (grasp, task) pair, in
batches of 32 pairs, timed on ``--naive-pairs`` pairs.  Training: samples (grasps) per second of the
quick-profile batch shape (4 objects × 512 grasps).  Objects are procedural (no pipeline run needed); the
weights are the trained model when it exists, else freshly initialised (speed does not depend on them).
Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from bakgrasp import catalog
from bakgrasp.config import defaults
from bakgrasp.grasp import encode, grid, sample_surface
from bakgrasp.model import TOGCNN, load_model
from bakgrasp.objects.ingest import procedural_record


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--naive-pairs", type=int, default=96)
    ap.add_argument("--model", default="data/model/model.pt")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    a = ap.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    model = load_model(a.model)[0] if Path(a.model).exists() else TOGCNN(defaults().model).eval()
    space = defaults().grasp
    cats = [catalog.CATEGORY_NAMES[(k * 5) % 13] for k in range(a.objects)]
    items = []
    for c in cats:
        rec = procedural_record(c, 0)
        pts, nrm, _ = sample_surface(rec.mesh, space.points, seed=rec.seed)
        feats = torch.from_numpy(encode(grid(space, pts, nrm), rec.voxel_transform, 50, space.d_scale))
        tasks = torch.tensor([catalog.TASK_INDEX[t] for t in catalog.get(c).tasks])
        items.append((torch.from_numpy(rec.voxels.astype(np.float32))[None, None], feats, tasks))
    with torch.no_grad():
        model.score(*items[0])  # warm-up
        fast = float("inf")
        for _ in range(5):  # the fastest of 5 passes (a shared VM's timings wander)
            t0 = time.perf_counter()
            pairs = 0
            for vox, feats, tasks in items:
                model.score(vox, feats, tasks)
                pairs += len(feats) * len(tasks)
            fast = min(fast, time.perf_counter() - t0)
        vox, feats, tasks = items[0]
        idx = torch.arange(a.naive_pairs)
        g_i, t_i = idx % len(feats), tasks[idx % len(tasks)]
        t0 = time.perf_counter()
        for s in range(0, a.naive_pairs, 32):
            sl = slice(s, s + 32)
            b = len(g_i[sl])
            xi, z = model.heads(
                model.grasp_code(model.encode(vox.expand(b, -1, -1, -1, -1)), feats[g_i[sl], None]), t_i[sl]
            )  # per pair: all tasks' heads cost ~nothing beside the encoder
        naive = time.perf_counter() - t0
    # training throughput, quick-profile batch shape
    train_model = TOGCNN(defaults().model)
    opt = torch.optim.AdamW(train_model.parameters(), lr=1e-3)
    vb = torch.cat([it[0] for it in items[:4]] * (4 // min(4, len(items)) + 1))[:4]
    gb = torch.stack([it[1][:512] for it in (items * 4)[:4]])
    steps = 5
    for k in range(steps + 1):
        if k == 1:
            t0 = time.perf_counter()
        xi, z = train_model(vb, gb)
        loss = xi.square().mean() + z.square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    train_s = time.perf_counter() - t0
    out = {
        "objects": len(items),
        "categories": cats,
        "pairs": pairs,
        "seconds": fast,
        "scores_per_s": pairs / fast,
        "naive_pairs": a.naive_pairs,
        "naive_scores_per_s": a.naive_pairs / naive,
        "speedup": (pairs / fast) / (a.naive_pairs / naive),
        "train_samples_per_s": steps * 4 * 512 / train_s,
        "threads": torch.get_num_threads(),
    }
    out["summary"] = (
        f"TOG-CNN scoring, {len(items)} objects × 4,500 grasps × their tasks: {out['scores_per_s']:,.0f} "
        f"scores/s encode-once vs {out['naive_scores_per_s']:,.0f} per (grasp, task) ({out['speedup']:,.0f}×); "
        f"training {out['train_samples_per_s']:,.0f} grasp samples/s"
    )
    print(
        f"encode-once: {pairs:,} grasp-task scores on {len(items)} objects in {fast:.2f} s = "
        f"{out['scores_per_s']:,.0f} scores/s"
    )
    print(f"naive (full network per pair): {out['naive_scores_per_s']:,.1f} scores/s -> speedup {out['speedup']:,.0f}x")
    print(f"training: {out['train_samples_per_s']:,.0f} grasp samples/s (4 objects x 512 grasps per step)")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
