"""One paper-scale TOG-CNN epoch: the current trainer vs the plain reference it replaced, side by side.

    python benchmarks/train_throughput.py [--train 423] [--val 91] [--grasps 1024] [--threads 0]

An epoch = a training pass over ``--train`` objects × ``--grasps`` grasps (batches of the paper profile's
``train.batch_objects``) plus validation on ``--val`` objects, on synthetic shards of the paper's shapes
(ellipsoid voxel grids, 4,500 random grasps per object: the speed does not depend on the content).

* **current** — ``bakgrasp.learn.train.train_epoch`` + ``validate`` with the paper profile's settings:
  bf16 autocast where the CPU has bf16 instructions (``train.precision: auto``), the vertical rotation
  gathered per slice, dropout masks from ``torch.rand``, trilinear features by row gathers, the trunk's
  per-object part once per object, fused AdamW, validation batches assembled once.
* **reference** — the same epoch as the trainer did it before: fp32, eager, the general per-cell voxel
  rotation, ``nn.Dropout``, ``F.grid_sample``, the full trunk per grasp, unfused AdamW, validation batches
  re-assembled every epoch.

Both run the same samples (same seeds); each is timed over ``--repeats`` epochs and its fastest counts
(timings on a shared VM wander by ±20 %). Last line: JSON with ``epoch_s``, ``reference_epoch_s``,
``speedup``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from bakgrasp.config import defaults
from bakgrasp.grasp import Grasps, feature_point
from bakgrasp.io import write_json, write_npy
from bakgrasp.learn import dataset as D
from bakgrasp.learn import train as T
from bakgrasp.model import TOGCNN, gripper_crop, use_bf16

TASKS = ["handover", "screw", "cut", "pour", "support", "pound"]


def synthetic_shards(folder: Path, n_train: int, n_val: int, grasps: int = 4500, res: int = 50, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    n = n_train + n_val
    cells = np.indices((res,) * 3).reshape(3, -1).T + 0.5 - res / 2
    vox = np.stack([(((cells / rng.uniform(5, 24, 3)) ** 2).sum(1) <= 1).reshape((res,) * 3) for _ in range(n)])
    T4 = np.eye(4)
    T4[:3, :3] *= 100.0
    T4[:3, 3] = res / 2
    objs = [
        dict(
            object_id=f"o{i:04d}",
            category="mug",
            variant="v",
            split="train" if i < n_train else "val",
            start=i * grasps,
            stop=(i + 1) * grasps,
            transform=T4.tolist(),
            labelled=True,
            radius=0.2,
        )
        for i in range(n)
    ]
    N = n * grasps
    pts, nrm = rng.uniform(-0.2, 0.2, (N, 3)), rng.normal(size=(N, 3))
    x = (
        Grasps(
            pts,
            nrm / np.linalg.norm(nrm, axis=1, keepdims=True),
            rng.uniform(0, np.pi / 2, N),
            rng.choice([0.0, 0.02, 0.04], N),
        )
        .array()
        .astype(np.float32)
    )
    zeta = rng.choice([-1, 0, 1], (N, 6)).astype(np.int8)
    write_npy(folder / "voxels.npy", vox.astype(np.uint8))
    for k, v in dict(
        x=x,
        xi=rng.uniform(0, 1, (N, 3)).astype(np.float32),
        zeta=zeta,
        outcome=rng.integers(0, 4, N).astype(np.int8),
        contact_unsuitable=zeta.copy(),
    ).items():
        write_npy(folder / f"{k}.npy", v)
    write_json(
        folder / "index.json",
        dict(
            objects=objs,
            tasks=TASKS,
            splits={"train": n_train, "val": n_val, "test": 0},
            params_hash="synthetic",
            grasps_settings_hash="synthetic",
            resolution=res,
        ),
    )


class ReferenceTOGCNN(TOGCNN):
    """The network as the trainer ran it before: ``nn.Dropout``, ``F.grid_sample``, the full trunk per grasp."""

    def __init__(self, cfg):
        super().__init__(cfg)
        self.drop1 = torch.nn.Dropout(cfg.dropout)

    def grasp_code(self, enc, grasps):
        grasps = grasps.float()
        B, G, _ = grasps.shape
        loc = feature_point(grasps).flip(-1).reshape(B, G, 1, 1, 3)  # grid_sample's axis order (W, H, D)
        local = [
            F.grid_sample(m, loc.to(m.dtype), mode="bilinear", padding_mode="border", align_corners=False)
            .reshape(B, m.shape[1], G)
            .transpose(1, 2)
            for m in enc["maps"]
        ]
        if self.crop_mlp is not None:  # the network's gripper crop, as the current one computes it
            local.append(self.crop_mlp(gripper_crop(enc["voxels"], grasps, self.crop_offsets)))
        g = enc["g"][:, None, :].expand(B, G, enc["g"].shape[-1])
        return self.trunk(torch.cat([g, *local, self.grasp_mlp(grasps)], dim=-1))


def general_rotation(vox: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The per-cell rotation the data path used for every rotation (before the per-slice gather)."""
    Dn = vox.shape[0]
    if np.allclose(R, np.eye(3)):
        return vox.copy()
    c = Dn / 2.0
    idx = np.indices(vox.shape).reshape(3, -1).T + 0.5 - c
    src = np.floor(idx @ R + c).astype(np.int64)
    ok = ((src >= 0) & (src < Dn)).all(axis=1)
    out = np.zeros(Dn**3, dtype=vox.dtype)
    out[ok] = vox[src[ok, 0], src[ok, 1], src[ok, 2]]
    return out.reshape(vox.shape)


@contextmanager
def reference_data_path():
    fast = D.rotate_voxels
    D.rotate_voxels = general_rotation
    try:
        yield
    finally:
        D.rotate_voxels = fast


def epochs(shards: D.Shards, st, model_cls, fused: bool, cached_val: bool, repeats: int) -> tuple[float, dict]:
    """The fastest of ``repeats`` epochs (a shared VM's timings wander by ±20 %) and that epoch's figures."""
    device = torch.device("cpu")
    cfg = defaults(["profile=paper"])
    torch.manual_seed(st.seed)
    model = model_cls(cfg.model)
    opt = torch.optim.AdamW(model.parameters(), lr=st.lr, weight_decay=st.weight_decay, fused=fused)
    d_scale = cfg.grasp.d_scale
    tr = D.GraspDataset(shards, shards.split("train"), st.grasps_per_object, st.rotation, st.seed, d_scale, st.repeats)
    va = D.GraspDataset(shards, shards.split("val"), st.val_grasps, "none", st.seed + 1, d_scale)
    names = [o["object_id"] for o in shards.objects]
    cached = [b for b in torch.utils.data.DataLoader(va, batch_size=st.batch_objects)] if cached_val else None
    best = (float("inf"), {})
    for epoch in range(repeats):
        t0 = time.perf_counter()
        means, samples = T.train_epoch(model, opt, tr, st, device, epoch, names)
        val_batches = cached if cached_val else torch.utils.data.DataLoader(va, batch_size=st.batch_objects)
        val = T.validate(model, val_batches, st, device)
        best = min(best, (time.perf_counter() - t0, {"samples": samples, **means, **val}), key=lambda r: r[0])
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", type=int, default=423)
    ap.add_argument("--val", type=int, default=91)
    ap.add_argument("--grasps", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2, help="epochs timed per trainer (the fastest counts)")
    a = ap.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    st = defaults(["profile=paper"]).train.replace(grasps_per_object=a.grasps)
    with tempfile.TemporaryDirectory() as tmp:
        synthetic_shards(Path(tmp), a.train, a.val)
        shards = D.Shards(tmp)
        fast_s, fast = epochs(shards, st, TOGCNN, fused=True, cached_val=True, repeats=a.repeats)
        with reference_data_path():
            ref_s, ref = epochs(
                shards, st.replace(precision="fp32"), ReferenceTOGCNN, fused=False, cached_val=False, repeats=a.repeats
            )
    bf16 = use_bf16(torch.device("cpu"), st.precision)
    print(
        f"epoch of {a.train} objects x {a.grasps} grasps + validation on {a.val} objects, "
        f"{torch.get_num_threads()} threads"
    )
    print(
        f"current   {fast_s:7.2f} s  ({fast['samples'] / fast_s:,.0f} grasp samples/s; "
        f"{'bf16 autocast' if bf16 else 'fp32'}; train loss {fast['loss']:.4f}, val loss {fast['val_loss']:.4f})"
    )
    print(
        f"reference {ref_s:7.2f} s  ({ref['samples'] / ref_s:,.0f} grasp samples/s; fp32; "
        f"train loss {ref['loss']:.4f}, val loss {ref['val_loss']:.4f})"
    )
    print(f"speedup   {ref_s / fast_s:7.2f}x")
    out = {
        "objects": a.train,
        "val_objects": a.val,
        "grasps_per_object": a.grasps,
        "threads": torch.get_num_threads(),
        "precision": "bf16" if bf16 else "fp32",
        "epoch_s": fast_s,
        "reference_epoch_s": ref_s,
        "speedup": ref_s / fast_s,
        "samples_per_s": fast["samples"] / fast_s,
        "reference_samples_per_s": ref["samples"] / ref_s,
        "summary": f"one paper-scale epoch ({a.train} objects × {a.grasps} grasps + validation on {a.val}): "
        f"{fast_s:.1f} s vs {ref_s:.1f} s for the reference trainer ({ref_s / fast_s:.1f}×)",
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
