"""Test-set novelty of an ingested object library, without simulating or training.

For each protocol (objects, variants, categories) the shard stage's split is applied to the ingested
objects and every test object's nearest-training voxel IoU is taken (``bakgrasp.learn.baselines``);
the per-category medians are the figure the generator's ranges are judged by (> 0.95: near-copies).

    python scripts/novelty.py --params params.yaml [--protocols objects variants]

Prints a table per protocol; the last line is JSON.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from omegaconf import OmegaConf

from bakgrasp.config import load_params
from bakgrasp.learn.baselines import iou_matrix, novelty
from bakgrasp.objects.store import load_objects
from bakgrasp.pipeline.shard import protocol_split


def protocol_novelty(objs, shard_cfg, protocol: str) -> dict:
    """Per-category median and overall quantiles of the test objects' nearest-training IoU."""
    ids, cats, vars_ = [o.object_id for o in objs], [o.category for o in objs], [o.variant for o in objs]
    split = protocol_split(ids, cats, vars_, OmegaConf.merge(shard_cfg, {"split": protocol}))
    train = [k for k, o in enumerate(objs) if split[o.object_id] == "train"]
    test = [k for k, o in enumerate(objs) if split[o.object_id] == "test"]
    vox = np.stack([o.voxels for o in objs])
    return novelty(iou_matrix(vox[test], vox[train]).max(1), [cats[k] for k in test])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--protocols", nargs="+", default=["objects", "variants"])
    a = ap.parse_args()
    cfg = load_params(a.params)
    objs = load_objects(f"{cfg.paths.data}/objects")
    out = {}
    for p in a.protocols:
        out[p] = protocol_novelty(objs, cfg.shard, p)
        print(f"{p}: median {out[p]['iou_median']:.3f} [q10 {out[p]['iou_q10']:.3f}, q90 {out[p]['iou_q90']:.3f}]")
        for c, m in out[p]["by_category"].items():
            print(f"  {c:12s} {m:.3f}{'  near-copies' if m > 0.95 else ''}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
