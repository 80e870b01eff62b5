"""A Hydra training sweep: jobs read the pipeline's data, write their own folders, score the validation
split, log loadable MLflow models under one parent run that names the best job."""

from __future__ import annotations

import subprocess
import sys

import mlflow
import numpy as np
import pytest


def _tree(folder):
    return sorted((str(p.relative_to(folder)), p.stat().st_mtime_ns) for p in folder.rglob("*"))


def test_a_two_job_train_sweep_logs_validation_metrics_and_models_under_one_parent(
    dataset, tmp_path, clean_env, root, tiny_net_overrides
):
    from bakgrasp.learn.dataset import Shards

    data = dataset / "data"
    before = _tree(data)
    db = tmp_path / "mlflow.db"
    cmd = [
        sys.executable,
        "stages/train.py",
        "-m",
        "train.lr=0.001,0.003",
        f"paths.data={data}",
        f"tracking.uri=sqlite:///{db}",
        "tracking.enabled=true",
        "executor.workers=1",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        *tiny_net_overrides,
    ]
    r = subprocess.run(cmd, cwd=root, env=clean_env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-4000:]
    assert "sweep: best job train: train.lr=" in r.stdout + r.stderr, (r.stdout + r.stderr)[-2000:]
    for job in (0, 1):  # outputs in the job folders; the pipeline's data untouched
        assert (tmp_path / "sweep" / str(job) / "data" / "model" / "model.pt").is_file()
        assert (tmp_path / "sweep" / str(job) / "reports" / "metrics" / "train.json").is_file()
    assert _tree(data) == before and not (data / "model").exists()

    client = mlflow.MlflowClient(f"sqlite:///{db}")
    runs = client.search_runs([client.get_experiment_by_name("bakgrasp/train").experiment_id])
    parents = [x for x in runs if x.data.tags.get("bakgrasp.sweep") == "true"]
    children = [x for x in runs if "mlflow.parentRunId" in x.data.tags]
    assert len(parents) == 1 and len(children) == 2
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parents[0].info.run_id}
    assert {c.data.tags["mlflow.runName"] for c in children} == {"train: train.lr=0.001", "train: train.lr=0.003"}
    vals = {c.info.run_id: c.data.metrics["val_MAP"] for c in children}
    assert all(0.0 <= v <= 1.0 for v in vals.values())
    best = client.get_run(parents[0].info.run_id)
    assert best.data.tags["bakgrasp.best_run_id"] == max(vals, key=vals.get)
    assert best.data.metrics["best_val_MAP"] == max(vals.values())

    # the logged model loads by URI (and by the registry's name) and scores grasps like the file it wraps
    from bakgrasp.model import load_model
    from bakgrasp.pipeline.mlflow_model import COLUMNS, score_grasps

    child = children[0]
    shards = Shards(data / "shards")
    i = shards.split("val")[0]
    grasps = np.asarray(shards.x[shards.rows(i)][:5], dtype=np.float64)
    inp = {
        "voxels": np.asarray(shards.voxels[i], dtype=np.float32),
        "transform": np.asarray(shards.objects[i]["transform"], dtype=np.float64),
        "grasps": grasps,
    }
    from bakgrasp.pipeline import tracking

    tracking._set_uri(f"sqlite:///{db}")  # as the stages do: later stages in this process ignore the exported env
    loaded = mlflow.pyfunc.load_model(f"runs:/{child.info.run_id}/model")
    out = loaded.predict(inp)
    assert list(out.columns) == COLUMNS and out.shape == (5, len(COLUMNS))
    single = loaded.predict({k: v.astype(np.float32) for k, v in inp.items()})  # compatible dtypes are cast
    assert np.allclose(single.to_numpy(), out.to_numpy(), atol=1e-5)
    with pytest.raises(Exception, match="bakgrasp model input grasps: dtype <U"):
        loaded.predict({**inp, "grasps": inp["grasps"].astype(str)})
    with pytest.raises(Exception, match=r"bakgrasp model input transform: shape \(3, 3\)"):
        loaded.predict({**inp, "transform": np.eye(3)})
    job = 0 if child.data.tags["mlflow.runName"].endswith("0.001") else 1  # the sweep's first value is job 0
    job_model = tmp_path / "sweep" / str(job) / "data" / "model" / "model.pt"
    net, meta = load_model(job_model)
    ref = score_grasps(net, meta, job_model, **inp)
    assert np.allclose(out.to_numpy(), ref, atol=1e-5)
    assert client.search_model_versions("name='bakgrasp-togcnn'") == []  # a sweep's jobs register nothing
    from bakgrasp.planner.planner import resolve_model  # the planner takes the run's URI too

    local = resolve_model(f"runs:/{child.info.run_id}/model")
    assert local.read_bytes() == job_model.read_bytes()
    assert 0.0 <= out["zeta_handover"].min() and out["zeta_handover"].max() <= 1.0
