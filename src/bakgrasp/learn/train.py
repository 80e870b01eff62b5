"""The ``train`` stage: the TOG-CNN on the train split, early stopping on the validation loss.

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
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..config import code_fingerprint, section_hash, settings
from ..errors import BadData, MissingInput, StaleInput
from ..io import atomic_path, write_json
from ..metrics import train_metrics, write_metrics
from ..model import TOGCNN, autocast, machine_info, save_model, use_bf16  # noqa: F401 — the precision policy lives with the network
from ..progress import progress
from ..schema import ModelConfig, TrainSettings
from ..tracking import stage_run
from .dataset import GraspDataset, Shards

log = logging.getLogger(__name__)
PARAMS = ("grasp", "model", "train", "paths")


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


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
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(ξ̂, ζ logits, ζ, mask) of a batch for the tasks that apply to one of its objects: the task head runs
    only for those (a batch of 4 objects rarely needs all 6), the others would be masked out anyway."""
    m = batch["mask"]
    tasks = torch.nonzero(m.flatten(0, 1).any(0)).flatten()
    xi_hat, z = model(batch["voxels"], batch["grasps"], tasks)
    return xi_hat, z, batch["zeta"][..., tasks], m[..., tasks]


def losses(
    model: TOGCNN, batch: dict[str, torch.Tensor], st: TrainSettings, outputs: tuple[torch.Tensor, ...] | None = None
) -> dict[str, torch.Tensor]:
    """The loss terms of a batch; ``outputs`` = :func:`forward`'s when the caller already ran the network."""
    xi_hat, z, zeta, m = outputs if outputs is not None else forward(model, batch)
    mse = F.mse_loss(xi_hat.float(), batch["xi"])
    bce = F.binary_cross_entropy_with_logits(z.float()[m], zeta[m]) if m.any() else torch.zeros((), device=z.device)
    return {"loss": st.xi_weight * mse + st.zeta_weight * bce, "xi_mse": mse, "zeta_bce": bce}


def _to(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


@torch.no_grad()
def validate(model: TOGCNN, loader, st: TrainSettings, device: torch.device) -> dict[str, float]:
    """Mean losses and ζ accuracy over ``loader`` (any iterable of batches: the validation batches are the
    same every epoch, so the trainer builds them once)."""
    model.eval()
    tot: dict[str, float] = {}
    n = 0
    correct, count = 0.0, 0
    for batch in loader:
        batch = _to(batch, device)
        with autocast(device, st.precision):
            outputs = forward(model, batch)
            out = losses(model, batch, st, outputs)
        for k, v in out.items():
            tot[k] = tot.get(k, 0.0) + float(v)
        _, z, zeta, m = outputs
        correct += float(((z.float()[m] > 0) == (zeta[m] > 0.5)).sum())
        count += int(m.sum())
        n += 1
    res = {f"val_{k}": v / max(n, 1) for k, v in tot.items()}
    res["val_zeta_accuracy"] = correct / max(count, 1)
    return res


def epoch_plots(reports: str | Path):
    """The per-epoch curves for ``dvc plots`` in dvclive's layout, as DVC's own example project keeps them:
    ``reports/train_live/plots/metrics/<name>.tsv`` (``step`` = epoch).  A run starts the folder afresh (a
    resumed one replays its history first).  The stage's metrics stay ``reports/metrics/train.json``, like every
    stage's; dvclive's own ``metrics.json`` beside the curves holds the last epoch's values."""
    from dvclive import Live

    return Live(dir=str(Path(reports) / "train_live"), dvcyaml=False, save_dvc_exp=False, report=None)


def log_epoch(live, row: dict[str, Any]) -> None:
    for k, v in row.items():
        if k not in ("epoch", "lr"):
            live.log_metric(k, float(v))
    live.next_step()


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
    nb = samples = 0
    for batch in loader:
        batch = _to(batch, device)
        with autocast(device, st.precision):
            out = losses(model, batch, st)
        check_finite_loss(out, {**batch, "lr": opt.param_groups[0]["lr"]}, names, epoch)
        opt.zero_grad(set_to_none=True)
        out["loss"].backward()
        opt.step()
        for k, v in out.items():
            tot[k] = tot.get(k, 0.0) + float(v.detach())
        nb += 1
        samples += int(batch["grasps"].shape[0] * batch["grasps"].shape[1])
    return {k: v / max(nb, 1) for k, v in tot.items()}, samples


def train_hash(cfg: Any, shards: Shards) -> str:
    """What a checkpoint must match to be resumed: every setting that changes the result — ``train.epochs``
    included (the cosine schedule's length is the epoch count: a run of other length is another run)."""
    tr = cfg.train.to_dict()
    code = code_fingerprint("model.py", "grasp.py", "learn/train.py", "learn/dataset.py")
    return section_hash(cfg, ("grasp", "model"), extra=[tr, shards.index["params_hash"], code])


def _after_epoch(epoch: int) -> None:
    """Hook between epochs (tests interrupt a run here)."""


def check_finite_loss(out: dict[str, torch.Tensor], batch: dict[str, Any], names: list[str], epoch: int) -> None:
    """Stop on a NaN/inf loss, naming the batch's objects (a bad input, or a learning rate that diverged)."""
    if not bool(torch.isfinite(out["loss"].detach())):
        terms = {k: float(v.detach()) for k, v in out.items()}
        objs = sorted({names[int(i)] for i in batch["object"].tolist()})
        raise BadData(
            f"train: non-finite loss {terms} at epoch {epoch} on a batch of objects {objs} "
            f"(check their grasp tables, or lower train.lr={float(batch['lr'])})"
        )


def run_train(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    st = cfg.train
    if st.threads > 0:
        torch.set_num_threads(st.threads)
    device = pick_device(st.device)
    shards = Shards(Path(cfg.paths.data) / "shards")
    train_ids, val_ids = shards.split("train"), shards.split("val")
    if not train_ids:
        raise MissingInput(f"no training objects in {shards.folder} (splits {shards.index['splits']})")
    out = Path(cfg.paths.data) / "model"
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"
    want = train_hash(cfg, shards)

    torch.manual_seed(st.seed)
    model = TOGCNN(model_config(cfg, shards.resolution)).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=st.lr, weight_decay=st.weight_decay, fused=True)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(st.epochs, 1))
    state = dict(epoch=0, best=float("inf"), best_epoch=-1, bad=0, history=[], seconds=0.0, samples=0)
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    if ckpt_path.exists():
        try:
            ck = torch.load(ckpt_path, map_location=device, weights_only=True)
            if ck.get("params_hash") == want:
                model.load_state_dict(ck["model"])
                opt.load_state_dict(ck["optimizer"])
                sched.load_state_dict(ck["scheduler"])
                best_state = ck["best_model"]
                state = ck["state"]
                log.info("train: resuming after epoch %d", state["epoch"])
            else:
                log.info("train: checkpoint made with other params; starting over")
        except Exception as exc:  # noqa: BLE001 — a truncated checkpoint: start over, say why
            log.warning("train: cannot read %s (%s); starting over", ckpt_path, exc)

    d_scale = cfg.grasp.d_scale
    train_set = GraspDataset(shards, train_ids, st.grasps_per_object, st.rotation, st.seed, d_scale, st.repeats)
    val_set = GraspDataset(shards, val_ids or train_ids, st.val_grasps, "none", st.seed + 1, d_scale)
    # fixed grasps, no rotation: the same batches every epoch, assembled once
    val_loader = [_to(b, device) for b in torch.utils.data.DataLoader(val_set, batch_size=st.batch_objects)]
    names = [o["object_id"] for o in shards.objects]
    with stage_run("train", cfg, PARAMS) as run, epoch_plots(cfg.paths.reports) as live:
        for h in state["history"]:  # a resumed run shows the whole curve
            run.log_metrics({k: v for k, v in h.items() if k != "epoch"}, step=int(h["epoch"]))
            log_epoch(live, h)
        bar = progress(
            range(state["epoch"], st.epochs), desc="train", unit="epoch", initial=state["epoch"], total=st.epochs
        )
        for epoch in bar:
            if state["bad"] >= st.patience:
                break
            t0 = time.perf_counter()
            means, samples = train_epoch(model, opt, train_set, st, device, epoch, names)
            state["samples"] += samples
            sched.step()
            row = {
                "epoch": epoch,
                **{f"train_{k}": v for k, v in means.items()},
                **validate(model, val_loader, st, device),
                "lr": float(opt.param_groups[0]["lr"]),
            }
            state["seconds"] += time.perf_counter() - t0
            if row["val_loss"] < state["best"] - 1e-5:
                state["best"], state["best_epoch"], state["bad"] = row["val_loss"], epoch, 0
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            else:
                state["bad"] += 1
            state["epoch"] = epoch + 1
            state["history"].append(row)
            with atomic_path(ckpt_path) as tmp:
                torch.save(
                    dict(
                        model=model.state_dict(),
                        optimizer=opt.state_dict(),
                        scheduler=sched.state_dict(),
                        best_model=best_state,
                        state=state,
                        params_hash=want,
                    ),
                    tmp,
                )
            run.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=epoch)
            log_epoch(live, row)
            bar.set_postfix(train=f"{row['train_loss']:.4f}", val=f"{row['val_loss']:.4f}")
            _after_epoch(epoch)
        model.load_state_dict(best_state)
        from .evaluate import split_scores  # evaluate imports this module

        val_scores = split_scores(model, shards, val_ids, device, d_scale) if val_ids else {}
        meta = dict(
            params_hash=want,
            best_epoch=int(state["best_epoch"]),
            best_val_loss=float(state["best"]),
            grasp=cfg.grasp.to_dict(),
            shards_hash=shards.index["params_hash"],
        )
        save_model(out / "model.pt", model, meta)
        report = dict(
            epochs=int(state["epoch"]),
            best_epoch=int(state["best_epoch"]),
            best_val_loss=float(state["best"]),
            early_stopped=bool(state["bad"] >= st.patience),
            train_objects=len(train_ids),
            val_objects=len(val_ids),
            device=str(device),
            seconds=float(state["seconds"]),
            train_samples_per_s=float(state["samples"] / max(state["seconds"], 1e-9)),
            machine=machine_info(device, st.precision),
            final=state["history"][-1] if state["history"] else {},
            validation=val_scores,
        )  # the best model on the validation split (learn.evaluate.split_scores)
        write_json(Path(cfg.paths.reports) / "train.json", report)
        write_metrics(cfg.paths.reports, "train", train_metrics(report))
        run.log_metrics({f"val_{k}": v for k, v in val_scores.items()})
        run.log_metrics(
            {
                "best_val_loss": report["best_val_loss"],
                "best_epoch": report["best_epoch"],
                "train_samples_per_s": report["train_samples_per_s"],
            }
        )
        run.mark_model(out / "model.pt")
        run.set_tags({"bakgrasp.input.shards": shards.index["params_hash"]})
        if run.run is not None:
            from .mlflow_model import log_scorer

            i = (val_ids or train_ids)[0]
            example = {
                "voxels": np.asarray(shards.voxels[i], dtype=np.float32),
                "transform": np.asarray(shards.objects[i]["transform"], dtype=np.float64),
                "grasps": np.asarray(shards.x[shards.rows(i)][:4], dtype=np.float64),
            }
            from ..tracking import in_sweep

            # only the pipeline's train stage registers (alias "pipeline"); a sweep's jobs log their model
            register = None if in_sweep() else cfg.tracking.register_model
            uri = log_scorer(out / "model.pt", example, register, {"bakgrasp.params_hash": want})
            log.info("train: MLflow model %s%s", uri, f" (registered as {register}@pipeline)" if register else "")
    log.info(
        "train: best val loss %.4f at epoch %d; validation %s",
        state["best"],
        state["best_epoch"],
        ", ".join(f"{k} {v:.3f}" for k, v in report["validation"].items()) or "–",
    )
    return report
