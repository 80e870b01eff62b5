"""MLflow: a stage run per stage with its params, sweeps grouped under one parent run."""
import subprocess
import sys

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
    assert r.data.tags["bakgrasp.stage"] == "ingest"
    arts = [a.path for a in client.list_artifacts(r.info.run_id)]
    assert "ingest.json" in arts and "ingest" in arts


def test_multirun_jobs_are_children_of_one_parent(root, tmp_path, tiny_overrides, clean_env):
    db = tmp_path / "mlflow.db"
    over = [o for o in tiny_overrides if not o.startswith(("tracking.enabled", "paths.data"))]
    cmd = [sys.executable, "stages/ingest.py", "-m", "objects.categories=[mug],[pan]", "objects.per_category=1",
           f"hydra.sweep.dir={tmp_path}/sweep", *over]
    r = subprocess.run(cmd, cwd=root, env=clean_env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    client = mlflow.MlflowClient(f"sqlite:///{db}")
    exp = client.get_experiment_by_name("bakgrasp/ingest")
    runs = client.search_runs([exp.experiment_id])
    parents = [x for x in runs if x.data.tags.get("bakgrasp.sweep") == "true"]
    children = [x for x in runs if "mlflow.parentRunId" in x.data.tags]
    assert len(parents) == 1 and len(children) == 2
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parents[0].info.run_id}
    assert parents[0].info.status == "FINISHED"
    assert {c.data.params["objects.categories"] for c in children} == {"['mug']", "['pan']"}
    assert {c.data.tags["mlflow.runName"] for c in children} == {"ingest: objects.categories=[mug]",
                                                                 "ingest: objects.categories=[pan]"}
    # a multirun job writes into its own folder, never the pipeline's data/
    assert (tmp_path / "sweep" / "0" / "data" / "objects" / "mug_0000.npz").is_file()
    assert (tmp_path / "sweep" / "1" / "data" / "objects" / "pan_0000.npz").is_file()
