"""MLflow: a stage run per stage with its params (sweeps: tests/learn/test_train_sweep.py)."""

import mlflow

from bakgrasp.pipeline import tracking
from bakgrasp.pipeline.ingest import run_ingest


def test_default_uri_is_sqlite_at_the_repo_root_and_env_wins(root, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.chdir(root)
    assert tracking.tracking_uri(None) == f"sqlite:///{root / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "sqlite:////tmp/elsewhere.db")
    assert tracking.tracking_uri(None) == "sqlite:////tmp/elsewhere.db"


def test_ingest_logs_a_run_with_params_and_metrics(compose, tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    cfg = compose("tracking.enabled=true", "objects.per_category=1", "objects.categories=[mug]")
    run_ingest(cfg)
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("bakgrasp/ingest")
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1
    r = runs[0]
    assert r.info.status == "FINISHED"
    assert r.data.params["objects.per_category"] == "1"
    assert r.data.params["voxel.resolution"] == "50"
    assert r.data.metrics["objects"] == 1.0
    assert r.data.tags["bakgrasp.stage"] == "ingest" and len(r.data.tags["bakgrasp.params_hash"]) == 16
    assert not any(k.startswith(("bo.", "train.")) for k in r.data.params)  # only the keys ingest reads
    arts = [a.path for a in client.list_artifacts(r.info.run_id)]
    assert "ingest.json" in arts and "ingest" in arts


def test_run_names_round_the_floats_a_search_proposes():
    from bakgrasp.pipeline.tracking import short_override

    assert short_override("train.lr=0.0012345678901234567") == "train.lr=0.001235"
    assert short_override("train.weight_decay=1.5e-05") == "train.weight_decay=1.5e-05"
    assert (
        short_override("train.epochs=16") == "train.epochs=16" and short_override("bench=ackley2d") == "bench=ackley2d"
    )


def test_a_moved_or_copied_project_keeps_its_models_loadable(tmp_path):
    """A store with a logged, registered model: after the folder moves, ``models:/…`` still loads (from the
    new place); a copy's store points at the copy's artifacts, not the original's."""
    import shutil

    import mlflow
    import numpy as np
    import torch

    from bakgrasp.config import defaults
    from bakgrasp.model import TOGCNN, save_model
    from bakgrasp.pipeline import tracking
    from bakgrasp.pipeline.mlflow_model import log_scorer

    first = tmp_path / "first"
    first.mkdir()
    torch.manual_seed(0)
    cfg = defaults(
        [
            "model.channels=[4,8,8,8]",
            "model.hidden=16",
            "model.global_dim=8",
            "model.grasp_dim=8",
            "model.task_hidden=8",
        ]
    ).model
    save_model(first / "model.pt", TOGCNN(cfg), {"grasp": defaults().grasp.to_dict()})
    uri = f"sqlite:///{first / 'mlflow.db'}"
    tracking.ensure_store(uri)
    tracking.use_experiment(uri, "bakgrasp/train")
    example = {
        "voxels": np.zeros((50, 50, 50), np.float32),
        "transform": np.eye(4),
        "grasps": np.tile([0.0, 0, 0, 0, 0, 1, 0, 0], (3, 1)),
    }
    with mlflow.start_run():
        log_scorer(first / "model.pt", example, "bakgrasp-moved")
    moved = tmp_path / "moved"
    shutil.move(first, moved)
    uri = f"sqlite:///{moved / 'mlflow.db'}"
    tracking.ensure_store(uri)
    scores = mlflow.pyfunc.load_model("models:/bakgrasp-moved@pipeline").predict(example)
    assert scores.shape == (3, 9)
    copy = tmp_path / "copy"
    shutil.copytree(moved, copy)
    assert tracking.relocate_store(copy / "mlflow.db") == [(moved / "mlartifacts").resolve().as_uri()]
    client = mlflow.MlflowClient(f"sqlite:///{copy / 'mlflow.db'}")
    exp = client.get_experiment_by_name("bakgrasp/train")
    assert exp.artifact_location.startswith((copy / "mlartifacts").resolve().as_uri())
    assert tracking.relocate_store(copy / "mlflow.db") == []  # once moved, nothing left to move
