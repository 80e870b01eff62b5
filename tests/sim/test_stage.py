"""The simulate stage on tiny configs: report, determinism, resume after SIGKILL, executors, failures."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bakgrasp.io import read_json
from bakgrasp.pipeline.ingest import run_ingest
from bakgrasp.pipeline.simulate import run_simulate

TINY = ("grasp.points=20", "sim.label_samples=2000")


@pytest.fixture
def objects(compose):
    run_ingest(compose("objects.per_category=1", "objects.categories=[mug,hammer,spatula]"))


def _tables(tmp_path: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted((tmp_path / "data" / "grasps").glob("*.npz"))}


def test_report_tables_labels_and_figures(compose, objects, tmp_path):
    rep = run_simulate(compose(*TINY))
    assert rep["objects"] == 3 and rep["grasps_per_object"] == 180 and rep["grasps"] == 540
    assert sum(rep["outcomes"].values()) == 540 and set(rep["outcomes"]) == {
        "collision",
        "no_contact",
        "one_finger",
        "grasp",
    }
    assert rep["grasps_per_s_per_core"] > 0 and rep["failed"] == []
    assert read_json(tmp_path / "reports" / "simulate.json")["grasps"] == 540
    for f in ("grasps.png", "xi_hist.png"):
        assert (tmp_path / "reports" / "simulate" / f).stat().st_size > 5000
    with np.load(tmp_path / "data" / "grasps" / "hammer_0000.npz", allow_pickle=False) as z:
        assert z["x"].shape == (180, 8) and z["xi"].shape == (180, 3)
        ok = z["outcome"] == 3
        assert ((z["xi"] >= 0) & (z["xi"] <= 1)).all() and (z["xi"][~ok] == 0).all()
        # hammer: handover and pound apply, the other four tasks are masked
        assert (z["zeta"][:, [1, 2, 3, 4]] == -1).all() and set(np.unique(z["zeta"][:, [0, 5]])) <= {0, 1}
        # pound: exactly the handle points are suitable (part 1 = handle)
        np.testing.assert_array_equal(z["zeta"][:, 5] == 1, z["point_part"] == 1)
        assert (z["contact_unsuitable"][:, 5] >= 0).all()


def test_same_seed_same_bytes_and_rerun_reuses(compose, objects, tmp_path):
    cfg = compose(*TINY)
    run_simulate(cfg)
    first = _tables(tmp_path)
    rep = run_simulate(cfg)
    assert rep["reused"] == 3 and rep["simulated"] == 0
    for f in (tmp_path / "data" / "grasps").glob("*.npz"):
        f.unlink()
    run_simulate(cfg)
    assert _tables(tmp_path) == first
    rep = run_simulate(compose(*TINY, "sim.patch_tol=0.002"))  # other params: everything is redone
    assert rep["simulated"] == 3


def test_a_broken_object_is_recorded_and_the_rest_go_on(compose, objects, tmp_path):
    bad = tmp_path / "data" / "objects" / "mug_0000.npz"
    bad.write_bytes(bad.read_bytes()[:200])
    rep = run_simulate(compose(*TINY, "sim.max_failed_fraction=0.5"))
    assert rep["objects"] == 2 and [f["object_id"] for f in rep["failed"]] == ["mug_0000"]
    assert "unreadable" in rep["failed"][0]["reason"]


def test_missing_manifest_is_a_clear_error(compose):
    with pytest.raises(FileNotFoundError, match="run the ingest stage first"):
        run_simulate(compose(*TINY))


@pytest.mark.slow
def test_sigkill_then_resume_equals_an_uninterrupted_run(root, compose, objects, tmp_path, tiny_overrides, clean_env):
    cfg_args = [*tiny_overrides, *TINY[1:], "grasp.points=400"]  # slow enough to be killed part way
    run_simulate(compose(*TINY[1:], "grasp.points=400"))
    reference = _tables(tmp_path)
    grasps = tmp_path / "data" / "grasps"
    for f in grasps.glob("*.npz"):
        f.unlink()
    proc = subprocess.Popen(
        [sys.executable, "stages/simulate.py", *cfg_args],
        cwd=root,
        env=clean_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not list(grasps.glob("*.npz")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(f.name for f in grasps.glob("*.npz"))
    assert 1 <= len(done) < 3, f"kill should land part way (had {done})"
    rep = run_simulate(compose(*TINY[1:], "grasp.points=400"))
    assert rep["reused"] == len(done) and rep["simulated"] == 3 - len(done)
    assert _tables(tmp_path) == reference
    assert not list(grasps.glob(".*.tmp"))


@pytest.mark.slow
def test_local_pool_and_ray_give_identical_files(compose, objects, tmp_path, monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    run_simulate(compose(*TINY, "executor.workers=2"))
    local = _tables(tmp_path)
    for f in (tmp_path / "data" / "grasps").glob("*.npz"):
        f.unlink()
    import ray

    try:
        run_simulate(compose(*TINY, "executor=ray", "executor.workers=2"))
    finally:
        ray.shutdown()
    assert _tables(tmp_path) == local
