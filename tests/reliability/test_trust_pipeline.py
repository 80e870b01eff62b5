"""The pipeline at its edges: no silent reuse of a swapped input, write failures as one line before the work,
stale temporary files gone after a rerun, a half-made MLflow store repaired, sweeps launched together in
folders of their own, Ray bound to the loopback address, OBJ labels per polygon."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import trimesh

from bakgrasp.errors import StaleInput

from .conftest import ROOT, base, run_stage


def test_a_shard_array_swapped_for_another_runs_is_refused(work):
    """An ``xi.npy`` of the same shape from another simulation (another ``sim.seed``): the digests in
    ``index.json`` no longer match, so train and evaluate refuse it."""
    from bakgrasp.learn.dataset import Shards

    tmp, _ = work
    xi = tmp / "data" / "shards" / "xi.npy"
    a = np.load(xi)
    np.save(xi, np.clip(a[::-1] + 0.01, 0, 1).astype(a.dtype))
    with pytest.raises(StaleInput, match="xi.npy: its content"):
        Shards(tmp / "data" / "shards")


def test_a_swapped_grasp_table_gives_new_shards_and_a_new_training(work):
    """The shard stage's hash covers the grasp tables' digests: another table's content is another input."""
    from bakgrasp.pipeline.shard import run_shard

    tmp, make = work
    before = json.loads((tmp / "data" / "shards" / "index.json").read_text())
    table = sorted((tmp / "data" / "grasps").glob("*.npz"))[0]
    with np.load(table) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["xi"] = np.clip(arrays["xi"] * 0.5, 0, 1).astype(arrays["xi"].dtype)
    np.savez_compressed(table, **arrays)
    run_shard(make())
    after = json.loads((tmp / "data" / "shards" / "index.json").read_text())
    assert after["tables"][table.name] != before["tables"][table.name]
    assert after["params_hash"] != before["params_hash"]


def test_a_reports_path_that_is_a_file_fails_before_any_work(work):
    tmp, _ = work
    index = tmp / "data" / "shards" / "index.json"
    before = index.stat().st_mtime_ns
    (tmp / "reports").write_text("not a folder")
    r = run_stage("shard", *base(tmp), "hydra.run.dir=" + str(tmp / "hydra"))
    assert r.returncode == 2, r.stderr[-1500:]
    assert f"paths.reports={tmp / 'reports'}: is a file, not a folder" in r.stderr
    assert "Traceback" not in r.stderr and index.stat().st_mtime_ns == before  # no work done


def test_a_file_size_limit_is_one_line_and_exit_2(work):
    """``ulimit -f``: writes fail with EFBIG (Python ignores SIGXFSZ); the stage says so in one line."""
    tmp, _ = work
    shutil.rmtree(tmp / "data" / "objects")
    args = " ".join([*base(tmp), "hydra.run.dir=" + str(tmp / "hydra")])
    r = subprocess.run(
        ["bash", "-c", f"ulimit -f 8; exec {sys.executable} stages/ingest.py {args}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2, r.stderr[-1500:]
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("ingest: error: OSError") and "File too large" in last, r.stderr[-800:]


def test_temporary_files_of_a_killed_run_do_not_survive_a_successful_rerun(work):
    from bakgrasp.config import compose
    from bakgrasp.pipeline.shard import run_shard
    from bakgrasp.pipeline.stage import _run_checked

    tmp, _ = work
    stale = tmp / "data" / "shards" / ".xi.npy.k3j2h1.tmp"
    stale.write_bytes(b"half")
    old = time.time() - 60
    os.utime(stale, (old, old))
    _run_checked("shard", run_shard, lambda: compose(base(tmp), root=ROOT))
    assert not stale.exists()


def test_a_store_created_under_a_size_limit_is_never_half_made(tmp_path, clean_env):
    db = tmp_path / "mlflow.db"
    code = f"from bakgrasp.pipeline.tracking import ensure_store; ensure_store('sqlite:///{db}')"
    r = subprocess.run(
        ["bash", "-c", f'ulimit -f 300; exec {sys.executable} -c "{code}"'],
        env=clean_env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode != 0 and not db.exists()  # the failed creation left no store
    r = subprocess.run([sys.executable, "-c", code], env=clean_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and db.is_file(), r.stderr[-800:]
    assert not list(tmp_path.glob(".mlflow.db.*.tmp"))


@pytest.mark.parametrize("limit", [300, 600])
def test_a_half_made_store_is_repaired_with_a_message(tmp_path, clean_env, limit):
    """MLflow's own creation interrupted by a full disk (``ulimit -f``) at two points of its migration:
    leftover ``_alembic_tmp_*`` tables, or half the tables made; the next stage repairs it and says so."""
    db = tmp_path / "mlflow.db"
    make = f"import mlflow; mlflow.MlflowClient('sqlite:///{db}').search_experiments()"
    subprocess.run(
        ["bash", "-c", f'ulimit -f {limit}; exec {sys.executable} -c "{make}"'],
        env=clean_env,
        capture_output=True,
        timeout=300,
    )
    assert db.is_file()
    code = (
        f"from bakgrasp.pipeline.tracking import ensure_store; import mlflow; ensure_store('sqlite:///{db}'); "
        f"print(mlflow.MlflowClient('sqlite:///{db}').create_experiment('x'))"
    )
    r = subprocess.run([sys.executable, "-c", code], env=clean_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-1500:]
    assert "interrupted migration" in r.stderr or "half-made" in r.stderr, r.stderr[-800:]


def test_sweeps_launched_together_get_folders_of_their_own(clean_env, tmp_path):
    """Two processes resolve the configured sweep folder in the same second: the folders differ."""
    code = (
        "import os, sys; from omegaconf import OmegaConf; from hydra import compose, initialize_config_dir; "
        "OmegaConf.register_new_resolver('bakgrasp_pid', lambda: os.getpid()); "
        f"initialize_config_dir(config_dir='{ROOT / 'conf'}', version_base=None); "
        "cfg = compose('config', return_hydra_config=True); print(cfg.hydra.sweep.dir)"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=clean_env, stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    dirs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert all("/hydra/multirun/" in d for d in dirs) and dirs[0] != dirs[1], dirs


def test_ray_binds_a_local_node_to_the_loopback_address_and_says_which_cluster():
    from bakgrasp.parallel import RayExecutor

    kw, line = RayExecutor(num_cpus=2).init_kwargs(env={})
    assert kw["address"] == "local" and kw["_node_ip_address"] == "127.0.0.1" and "127.0.0.1" in line
    kw, line = RayExecutor().init_kwargs(env={"RAY_ADDRESS": "ray://head:10001"})
    assert kw["address"] == "ray://head:10001" and "$RAY_ADDRESS" in line and "_node_ip_address" not in kw
    kw, line = RayExecutor(address="head:6379").init_kwargs(env={"RAY_ADDRESS": "other:6379"})
    assert kw["address"] == "head:6379" and "wins over $RAY_ADDRESS=other:6379" in line


def test_obj_labels_per_quad_map_through_the_triangulation(tmp_path):
    """A box of six quads with one label per quad (the file's faces): twelve triangles, each its quad's."""
    from bakgrasp.objects.ingest import _per_polygon

    box = trimesh.creation.box((0.2, 0.03, 0.02))
    v = box.vertices
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    path = tmp_path / "k.obj"
    path.write_text(
        "".join(f"v {a} {b} {c}\n" for a, b, c in v)
        + "".join("f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads)
    )
    (tmp_path / "k.parts.txt").write_text("blade\nblade\nhandle\nhandle\nblade\nhandle\n")
    mesh = trimesh.load(path, force="mesh", process=False)
    assert len(mesh.faces) == 12
    out, labels, why = _per_polygon(path, "knife", mesh, None, "6 labels for 12 faces")
    assert why is None and len(out.faces) == 12
    assert labels.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 1, 1]
