"""The ``train`` stage: the TOG-CNN of :mod:`bakgrasp.learn.train` on the train split, a checkpoint per epoch
(resumed when its params hash matches), ``paths.model`` (best-validation weights + architecture), reports and MLflow."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from dvclive import Live

from ..config import settings
from ..errors import MissingInput
from ..io import atomic_path, write_json
from ..learn.dataset import GraspDataset, Shards
from ..learn.evaluate import split_scores
from ..learn.train import model_config, to_device, train_epoch, validate
from ..model import TOGCNN, machine_info, pick_device, save_model
from ..progress import progress
from .metrics import train_metrics, write_metrics
from .mlflow_model import log_scorer
from .stage import code_fingerprint, provenance, section_hash
from .tracking import in_sweep, stage_run

log = logging.getLogger(__name__)

PARAMS = ("grasp", "model", "train", "paths")


def epoch_plots(reports: str | Path):
    """The per-epoch curves for ``dvc plots`` in dvclive's layout, as DVC's own example project keeps them:
    ``reports/train_live/plots/metrics/<name>.tsv`` (``step`` = epoch).  A run starts the folder afresh (a
    resumed one replays its history first).  The stage's metrics stay ``reports/metrics/train.json``, like every
    stage's; dvclive's own ``metrics.json`` beside the curves holds the last epoch's values."""
    return Live(dir=str(Path(reports) / "train_live"), dvcyaml=False, save_dvc_exp=False, report=None)


def log_epoch(live, row: dict[str, Any]) -> None:
    for k, v in row.items():
        if k not in ("epoch", "lr"):
            live.log_metric(k, float(v))
    live.next_step()


def train_hash(cfg: Any, shards: Shards) -> str:
    """What a checkpoint must match to be resumed: every setting that changes the result — ``train.epochs``
    included (the cosine schedule's length is the epoch count: a run of other length is another run)."""
    tr = cfg.train.to_dict()
    code = code_fingerprint("model.py", "grasp.py", "learn/train.py", "pipeline/train.py", "learn/dataset.py")
    return section_hash(cfg, ("grasp", "model"), extra=[tr, shards.index["params_hash"], code])


def _after_epoch(epoch: int) -> None:
    """Hook between epochs (tests interrupt a run here)."""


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
    model_file = Path(cfg.paths.model)
    out = model_file.parent  # the checkpoint beside it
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
    val_loader = [to_device(b, device) for b in torch.utils.data.DataLoader(val_set, batch_size=st.batch_objects)]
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

        val_scores = split_scores(model, shards, val_ids, device, d_scale) if val_ids else {}
        meta = dict(
            params_hash=want,
            best_epoch=int(state["best_epoch"]),
            best_val_loss=float(state["best"]),
            grasp=cfg.grasp.to_dict(),
            shards_hash=shards.index["params_hash"],
        )
        save_model(model_file, model, meta)
        machine = machine_info(device, st.precision)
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
            machine=machine,
            final=state["history"][-1] if state["history"] else {},
            history=state["history"],  # the learning curves, every epoch (docs/model.md's diagnosis)
            validation=val_scores,
            provenance=provenance(cfg, PARAMS, {"train.seed": st.seed}, machine["precision"]),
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
        run.mark_model(model_file)
        run.set_tags({"bakgrasp.input.shards": shards.index["params_hash"]})
        if run.run is not None:
            i = (val_ids or train_ids)[0]
            example = {
                "voxels": np.asarray(shards.voxels[i], dtype=np.float32),
                "transform": np.asarray(shards.objects[i]["transform"], dtype=np.float64),
                "grasps": np.asarray(shards.x[shards.rows(i)][:4], dtype=np.float64),
            }

            # only the pipeline's train stage registers (alias "pipeline"); a sweep's jobs log their model
            register = None if in_sweep() else cfg.tracking.register_model
            uri = log_scorer(model_file, example, register, {"bakgrasp.params_hash": want})
            log.info("train: MLflow model %s%s", uri, f" (registered as {register}@pipeline)" if register else "")
    log.info(
        "train: best val loss %.4f at epoch %d; validation %s",
        state["best"],
        state["best_epoch"],
        ", ".join(f"{k} {v:.3f}" for k, v in report["validation"].items()) or "–",
    )
    return report
