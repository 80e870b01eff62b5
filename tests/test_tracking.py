"""MLflow: a stage run per stage with its params (sweeps: tests/learn/test_train_sweep.py)."""

import mlflow

from bakgrasp import tracking
from bakgrasp.objects.ingest import run_ingest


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


