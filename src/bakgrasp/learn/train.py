"""Training the TOG-CNN: the losses, one epoch, the validation pass.

Loss per batch (objects × grasps):  L = w_ξ · mean‖ξ̂ − ξ‖² (all grasps; ξ = 0 for failed grasps)
+ w_ζ · BCE(ζ̂, ζ) over the (grasp, task) pairs whose task applies to the object.
Adam with decoupled weight decay (AdamW: the usual choice for a small CNN with few hyper-parameters to
tune), a cosine learning-rate decay over ``train.epochs``.  Seeded: epoch e samples its batches, grasps,
rotations and dropout masks from seeds (seed, e), so a run resumed from its epoch-e checkpoint continues
exactly as an uninterrupted one.  CPU by default, CUDA when present (bf16 autocast there).

``data/model/``: ``checkpoint.pt`` after every epoch (model, optimiser, scheduler, early-stopping state,
history; resumed when its params hash matches) and ``model.pt`` (best-validation weights + architecture,
``torch.load(..., weights_only=True)``).  Report ``reports/train.json``; per-epoch losses and validation
metrics go to MLflow with step = epoch.
"""

from __future__ import annotations

import logging
from typing import Any

import torch
import torch.nn.functional as F

from .. import catalog
from ..errors import BadData, StaleInput
from ..model import TOGCNN, autocast
from ..schema import ModelConfig, TrainSettings
from .dataset import GraspDataset

log = logging.getLogger(__name__)


def model_config(cfg: Any, resolution: int) -> ModelConfig:
    """The model section, checked against the shards' grid (a network is built for one input size)."""
    if cfg.model.resolution != resolution:
        raise StaleInput(
            f"model.resolution={cfg.model.resolution} but the shards hold {resolution}³ voxel grids "
            "(made with another voxel.resolution): run ingest and its successors again"
        )
    return cfg.model


def forward(
    model: TOGCNN, batch: dict[str, torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(ξ̂, ζ logits, ζ, mask, the task indices) of a batch for the tasks that apply to one of its objects:
    the task head runs only for those (a batch of 4 objects rarely needs all 6), the others would be masked
    out anyway."""
    m = batch["mask"]
    tasks = torch.nonzero(m.flatten(0, 1).any(0)).flatten()
    xi_hat, z = model(batch["voxels"], batch["grasps"], tasks)
    return xi_hat, z, batch["zeta"][..., tasks], m[..., tasks], tasks


def losses(
    model: TOGCNN, batch: dict[str, torch.Tensor], st: TrainSettings, outputs: tuple[torch.Tensor, ...] | None = None
) -> dict[str, torch.Tensor]:
    """The loss terms of a batch; ``outputs`` = :func:`forward`'s when the caller already ran the network."""
    xi_hat, z, zeta, m, _ = outputs if outputs is not None else forward(model, batch)
    mse = F.mse_loss(xi_hat.float(), batch["xi"])
    bce = F.binary_cross_entropy_with_logits(z.float()[m], zeta[m]) if m.any() else torch.zeros((), device=z.device)
    return {"loss": st.xi_weight * mse + st.zeta_weight * bce, "xi_mse": mse, "zeta_bce": bce}


@torch.no_grad()
def diagnostics(batch: dict[str, torch.Tensor], outputs: tuple[torch.Tensor, ...]) -> dict[str, tuple[float, int]]:
    """The learning curves' terms of a batch as (sum, count): the squared error of each ξ and the BCE of
    each task over its applicable pairs (not part of the loss: what the diagnosis in docs/model.md reads)."""
    xi_hat, z, zeta, m, tasks = outputs
    err = (xi_hat.float() - batch["xi"]) ** 2
    out = {f"xi{j + 1}_mse": (float(err[..., j].sum()), int(err[..., j].numel())) for j in range(err.shape[-1])}
    for c, t in enumerate(tasks.tolist()):
        mc = m[..., c]
        if mc.any():
            bce = F.binary_cross_entropy_with_logits(z.float()[..., c][mc], zeta[..., c][mc], reduction="sum")
            out[f"bce_{catalog.TASKS[t]}"] = (float(bce), int(mc.sum()))
    return out


def _add(tot: dict[str, list[float]], terms: dict[str, tuple[float, int]]) -> None:
    for k, (v, n) in terms.items():
        acc = tot.setdefault(k, [0.0, 0])
        acc[0] += v
        acc[1] += n


def to_device(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


@torch.no_grad()
def validate(model: TOGCNN, loader, st: TrainSettings, device: torch.device) -> dict[str, float]:
    """Mean losses and ζ accuracy over ``loader`` (any iterable of batches: the validation batches are the
    same every epoch, so the trainer builds them once)."""
    model.eval()
    tot: dict[str, float] = {}
    terms: dict[str, list[float]] = {}
    n = 0
    correct, count = 0.0, 0
    for batch in loader:
        batch = to_device(batch, device)
        with autocast(device, st.precision):
            outputs = forward(model, batch)
            out = losses(model, batch, st, outputs)
        for k, v in out.items():
            tot[k] = tot.get(k, 0.0) + float(v)
        _add(terms, diagnostics(batch, outputs))
        _, z, zeta, m, _ = outputs
        correct += float(((z.float()[m] > 0) == (zeta[m] > 0.5)).sum())
        count += int(m.sum())
        n += 1
    res = {f"val_{k}": v / max(n, 1) for k, v in tot.items()}
    res["val_zeta_accuracy"] = correct / max(count, 1)
    res.update({f"val_{k}": v / max(c, 1) for k, (v, c) in terms.items()})
    return res


def train_epoch(
    model: TOGCNN,
    opt: torch.optim.Optimizer,
    train_set: GraspDataset,
    st: TrainSettings,
    device: torch.device,
    epoch: int,
    names: list[str],
) -> tuple[dict[str, float], int]:
    """One pass over the training set: (mean loss terms, grasp samples seen).  Seeded by (seed, epoch): the
    batch order, each item's grasps and rotation, and the dropout masks."""
    model.train()
    torch.manual_seed(st.seed * 100_003 + epoch)  # dropout masks of this epoch
    train_set.set_epoch(epoch)
    gen = torch.Generator().manual_seed(st.seed * 100_003 + epoch)
    loader = torch.utils.data.DataLoader(train_set, batch_size=st.batch_objects, shuffle=True, generator=gen)
    tot: dict[str, float] = {}
    terms: dict[str, list[float]] = {}
    nb = samples = 0
    for batch in loader:
        batch = to_device(batch, device)
        with autocast(device, st.precision):
            outputs = forward(model, batch)
            out = losses(model, batch, st, outputs)
        _add(terms, diagnostics(batch, outputs))
        check_finite_loss(out, {**batch, "lr": opt.param_groups[0]["lr"]}, names, epoch)
        opt.zero_grad(set_to_none=True)
        out["loss"].backward()
        opt.step()
        for k, v in out.items():
            tot[k] = tot.get(k, 0.0) + float(v.detach())
        nb += 1
        samples += int(batch["grasps"].shape[0] * batch["grasps"].shape[1])
    means = {k: v / max(nb, 1) for k, v in tot.items()}
    return {**means, **{k: v / max(c, 1) for k, (v, c) in terms.items()}}, samples


def check_finite_loss(out: dict[str, torch.Tensor], batch: dict[str, Any], names: list[str], epoch: int) -> None:
    """Stop on a NaN/inf loss, naming the batch's objects (a bad input, or a learning rate that diverged)."""
    if not bool(torch.isfinite(out["loss"].detach())):
        terms = {k: float(v.detach()) for k, v in out.items()}
        objs = sorted({names[int(i)] for i in batch["object"].tolist()})
        raise BadData(
            f"train: non-finite loss {terms} at epoch {epoch} on a batch of objects {objs} "
            f"(check their grasp tables, or lower train.lr={float(batch['lr'])})"
        )
