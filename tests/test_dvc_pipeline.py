"""The repository as a DVC project: stage list, repro, no-op second repro, `dvc exp run -S` changing output.

The pipeline is the smallest that crosses every stage boundary (``TINY``): the test is about DVC."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from bakgrasp.io import read_json

pytestmark = pytest.mark.slow


VENV_BIN = Path(sys.executable).parent
TINY = {
    "objects_base.yaml": [("categories: all", "categories: [mug, pan, hammer]")],
    "profile/quick.yaml": [
        ("objects_per_category: 6 ", "objects_per_category: 3 "),
        ("bo_runs: 4", "bo_runs: 2"),
        ("bo_trials: 30", "bo_trials: 8"),
        ("phi_study_runs: 3", "phi_study_runs: 2"),
        ("train_epochs: 16 ", "train_epochs: 2 "),
        ("train_grasps: 512", "train_grasps: 128"),
        ("train_repeats: 8", "train_repeats: 1"),
        ("emulate_pairs: [red_screwdriver/screw, red_hammer/pound, mug/handover]", "emulate_pairs: [mug/handover]"),
        ("emulate_runs: 2", "emulate_runs: 1"),
    ],
    "emulate/default.yaml": [("  topk: 10\n  trials: 10\n", "  topk: 4\n  trials: 4\n")],
    "bo/default.yaml": [
        (
            "phi_study:                   # beyond the paper: how the informed kernels cope with a poor phi\n"
            "  enabled: true",
            "phi_study:\n  enabled: false",
        )
    ],
}


def _run(args, cwd, env, check=True):
    """A command as a user types it in a fresh shell: ``dvc`` is the venv's (``.venv/bin/dvc``), and PATH
    holds no venv — the stages find the project's interpreter themselves (``stages/py``)."""
    if args[0] == "dvc":
        args = [str(VENV_BIN / "dvc"), *args[1:]]
    r = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


@pytest.fixture
def project(root: Path, tmp_path: Path, clean_env: dict) -> tuple[Path, dict]:
    """A fresh git+DVC checkout of the project's tracked files, limited to three categories for speed."""
    files = _run(["git", "ls-files", "-co", "--exclude-standard"], root, clean_env).stdout.split()
    dst = tmp_path / "proj"
    for f in files:
        src = root / f
        if src.is_symlink() and not f.startswith(("data/", "reports/")):  # conf/ → src/bakgrasp/conf
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            (dst / f).symlink_to(os.readlink(src))
        elif src.is_file() and not f.startswith(("data/", "reports/")):
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)
    (dst / ".venv").symlink_to(VENV_BIN.parent, target_is_directory=True)  # the clone's own venv, as make sets up
    path = ":".join(p for p in clean_env["PATH"].split(":") if Path(p) != VENV_BIN)
    env = dict(
        clean_env,
        PATH=path,
        GIT_AUTHOR_NAME="t",
        GIT_AUTHOR_EMAIL="t@t",
        GIT_COMMITTER_NAME="t",
        GIT_COMMITTER_EMAIL="t@t",
        BAKGRASP_ROOT=str(dst),
    )
    # the smallest pipeline that still crosses every stage boundary (the test is about DVC, not about results):
    # three categories of three objects (one per split), two epochs, two BO runs of 8 trials and no φ study,
    # one emulated pair of 4 trials
    for name, changes in TINY.items():
        cfg = dst / "conf" / name
        text = cfg.read_text()
        for old, new in changes:
            assert old in text, (name, old)
            text = text.replace(old, new)
        cfg.write_text(text)
    _run([sys.executable, "-m", "bakgrasp.config", "compose", "--out", "params.yaml"], dst, env)
    _run(["git", "init", "-q"], dst, env)
    _run(["git", "add", "-A"], dst, env)
    _run(["git", "commit", "-qm", "init"], dst, env)
    return dst, env


def _marked(status: dict) -> set[str]:
    """The stages whose `dvc status --json` entry lists a changed param (of params.yaml)."""
    return {
        stage
        for stage, entries in status.items()
        if any(isinstance(e, dict) and "params.yaml" in e.get("changed deps", {}) for e in entries)
    }


def test_stage_list_repro_noop_and_exp_run_changes_the_output(project):
    proj, env = project
    assert "ingest" in _run(["dvc", "stage", "list"], proj, env).stdout
    first = _run(["dvc", "repro"], proj, env)
    out = first.stdout + first.stderr
    assert "pybullet build time" not in out and "Creating initial MLflow database tables" not in out
    for line in (
        "ingest: ",
        "simulate: ",
        "shard: ",
        "train: best val loss",
        "evaluate: overall maxF1",
        "bo_bench ackley2d: final mean regret",
        "emulate: success within",
    ):
        assert line in out, f"no summary {line!r} in the repro output"
    for f in ("ingest", "simulate", "shard", "train", "synthetic_eval", "bo/summary", "emulate/summary"):
        prov = read_json(proj / "reports" / f"{f}.json")["provenance"]  # what made each stage's report
        assert prov["config_hash"] and prov["config_sections"] and prov["seeds"] is not None, f
        assert {"commit", "command", "machine", "precision"} <= set(prov), f
    rep = read_json(proj / "reports" / "ingest.json")
    params = yaml.safe_load((proj / "params.yaml").read_text())
    n = params["profile"]["objects_per_category"]  # TINY's
    assert rep["categories"] == {"mug": n, "pan": n, "hammer": n}
    obj = proj / "data" / "objects" / "mug_0000.npz"
    mtime = obj.stat().st_mtime_ns
    second = _run(["dvc", "repro"], proj, env)
    assert "didn't change" in second.stdout or "up to date" in second.stdout, second.stdout
    assert obj.stat().st_mtime_ns == mtime
    _run(["git", "add", "-A"], proj, env)
    _run(["git", "commit", "-qm", "baseline"], proj, env)
    # metrics hold no timings: rerunning stages with the same seed leaves `dvc metrics diff` empty
    _run(["dvc", "repro", "-f", "-s", "simulate"], proj, env)
    _run(["dvc", "repro", "-f", "-s", "evaluate"], proj, env)
    assert json.loads(_run(["dvc", "metrics", "diff", "--json"], proj, env).stdout or "{}") == {}
    # a stage is marked only by the params it reads: emulate reads bo's engine keys, not bo.runs
    file = proj / "params.yaml"
    text = file.read_text()
    assert f"  runs: {params['bo']['runs']}\n" in text and "  acquisition: logei\n" in text
    file.write_text(text.replace(f"  runs: {params['bo']['runs']}\n", "  runs: 9\n", 1))
    assert _marked(json.loads(_run(["dvc", "status", "--json"], proj, env).stdout)) == {"bo_bench"}
    file.write_text(text.replace("  acquisition: logei\n", "  acquisition: ucb\n", 1))
    assert _marked(json.loads(_run(["dvc", "status", "--json"], proj, env).stdout)) == {"bo_bench", "emulate"}
    file.write_text(text)
    # dvc exp run -S composes params.yaml from conf/ with the override (hydra.enabled in .dvc/config) and reruns
    # what reads it: the model and its reports follow the experiment's epoch count; ingest is not rerun
    _run(["dvc", "exp", "run", "-S", "train.epochs=1"], proj, env)
    assert read_json(proj / "reports" / "train.json")["epochs"] == 1
    assert "epochs: 1" in (proj / "params.yaml").read_text() and obj.stat().st_mtime_ns == mtime
    assert (proj / "mlflow.db").is_file()
    # the experiment's runs carry its name; evaluate's carries the id of the train run that made its model
    import mlflow

    client = mlflow.MlflowClient(f"sqlite:///{proj / 'mlflow.db'}")
    evals = client.search_runs(
        [client.get_experiment_by_name("bakgrasp/evaluate").experiment_id], order_by=["attributes.start_time DESC"]
    )
    assert evals[0].data.tags.get("dvc.exp_name") and evals[0].data.tags["dvc.exp_name"] in evals[0].info.run_name
    trains = client.search_runs(
        [client.get_experiment_by_name("bakgrasp/train").experiment_id], order_by=["attributes.start_time DESC"]
    )
    assert evals[0].data.tags["bakgrasp.upstream.train_run_id"] == trains[0].info.run_id
    # the registry: one version per pipeline training (baseline, experiment), the alias on the newest, tagged
    versions = client.search_model_versions("name='bakgrasp-togcnn'")
    newest = client.get_model_version_by_alias("bakgrasp-togcnn", "pipeline")
    assert len(versions) == 2 and int(newest.version) == max(int(v.version) for v in versions)
    assert newest.run_id == trains[0].info.run_id and {"bakgrasp.commit", "bakgrasp.params_hash"} <= set(newest.tags)
    from bakgrasp.pipeline import tracking
    from bakgrasp.planner.planner import resolve_model

    tracking._set_uri(f"sqlite:///{proj / 'mlflow.db'}")  # as the stages do (later stages ignore the exported env)
    assert resolve_model("models:/bakgrasp-togcnn@pipeline").read_bytes() == (proj / "data/model/model.pt").read_bytes()
    # data plots: the baseline's and the experiment's curves side by side, per benchmark, PR and loss
    diff = json.loads(_run(["dvc", "plots", "diff", "HEAD", "--json"], proj, env).stdout)
    for plot in ("bo_ackley2d", "bo_rastrigin10d", "pr_curves", "loss"):
        (vega,) = diff["data"][plot]
        assert vega["type"] == "vega" and {"HEAD", "workspace"} <= set(vega["revisions"]), (plot, vega["revisions"])
    assert not [e for e in diff.get("errors", []) if e.get("name") in ("bo_ackley2d", "pr_curves", "loss")]


def test_a_changed_dataset_folder_reruns_ingest_and_only_then(project, tmp_path):
    """objects=files: the sources stage hashes the folder's meshes, so DVC reruns ingest when one is added
    or deleted, and skips it when nothing changed."""
    import numpy as np

    from bakgrasp.objects.generators import generate

    proj, env = project
    meshes = tmp_path / "meshes"
    for name, seed in (("a", 0), ("b", 1)):
        (meshes / "mug").mkdir(parents=True, exist_ok=True)
        generate("mug", np.random.default_rng(seed)).mesh.export(str(meshes / "mug" / f"{name}.obj"))
    _run(
        [
            sys.executable,
            "-m",
            "bakgrasp.config",
            "compose",
            "objects=files",
            f"objects.root={meshes}",
            "--out",
            "params.yaml",
        ],
        proj,
        env,
    )
    _run(["dvc", "repro", "ingest"], proj, env)
    assert read_json(proj / "reports" / "ingest.json")["objects"] == 2
    same = _run(["dvc", "repro", "ingest"], proj, env).stdout
    assert "Stage 'ingest' didn't change" in same, same
    (meshes / "mug" / "b.obj").unlink()
    again = _run(["dvc", "repro", "ingest"], proj, env).stdout
    assert "Running stage 'ingest'" in again, again
    assert read_json(proj / "reports" / "ingest.json")["objects"] == 1
    assert not (proj / "data" / "objects" / "mug_b.npz").exists(), "the deleted mesh is gone downstream too"
    # a failing scan (the folder gone) fails its stage and leaves the previous list: ingest stays up to date
    sources = (proj / "data" / "sources.json").read_bytes()
    shutil.move(meshes, tmp_path / "moved")
    failed = _run(["dvc", "repro", "sources"], proj, env, check=False)
    assert failed.returncode != 0 and (proj / "data" / "sources.json").read_bytes() == sources
    shutil.move(tmp_path / "moved", meshes)
    assert "ingest" not in _run(["dvc", "status", "ingest"], proj, env).stdout.replace("Data and pipelines", "")
