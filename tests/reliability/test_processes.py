"""Processes and tracking: pool workers die with their parent, a fresh MLflow store survives two stages
starting at once, and a stage's run ends FAILED or KILLED when the stage does."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import mlflow
import psutil
import pytest

from bakgrasp.config import compose, settings
from bakgrasp.pipeline import tracking

from .conftest import ROOT, base

POOL = textwrap.dedent("""
    import time
    from bakgrasp.parallel import LocalExecutor, run_map

    def slow(i):
        time.sleep(60)
        return i

    if __name__ == "__main__":
        run_map(LocalExecutor(workers=2), slow, list(range(4)))
""")


@pytest.mark.slow
def test_pool_workers_die_with_a_killed_parent(tmp_path, clean_env):
    script = tmp_path / "pool.py"
    script.write_text(POOL)
    proc = subprocess.Popen([sys.executable, str(script)], cwd=ROOT, env=clean_env)
    parent = psutil.Process(proc.pid)
    deadline = time.time() + 60
    workers: list[psutil.Process] = []
    while time.time() < deadline and len(workers) < 2:
        workers = [c for c in parent.children(recursive=True) if "resource_tracker" not in " ".join(c.cmdline())]
        time.sleep(0.2)
    assert len(workers) >= 2, "the pool started"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert alive == [], f"workers outlived their parent: {[p.pid for p in alive]}"


RACE = textwrap.dedent("""
    import sys
    from bakgrasp.pipeline.tracking import ensure_store
    ensure_store(sys.argv[1])
""")


def test_two_stages_starting_at_once_on_a_fresh_store_both_succeed(tmp_path, clean_env):
    script = tmp_path / "race.py"
    script.write_text(RACE)
    for trial in range(2):
        uri = f"sqlite:///{tmp_path / f'fresh{trial}.db'}"
        procs = [
            subprocess.Popen(
                [sys.executable, str(script), uri], cwd=ROOT, env=clean_env, stderr=subprocess.PIPE, text=True
            )
            for _ in range(2)
        ]
        for p in procs:
            _, err = p.communicate(timeout=120)
            assert p.returncode == 0, err[-2000:]


def _runs(db, stage):
    client = mlflow.MlflowClient(f"sqlite:///{db}")
    exp = client.get_experiment_by_name(f"bakgrasp/{stage}")
    return client.search_runs([exp.experiment_id], order_by=["attributes.start_time ASC"])


def test_a_failing_stage_leaves_a_failed_run_opened_before_its_work(tmp_path):
    cfg = settings(compose([*base(tmp_path), "tracking.enabled=true"], root=ROOT))
    from bakgrasp.pipeline.shard import run_shard

    with pytest.raises(FileNotFoundError):
        run_shard(cfg)  # no grasp tables: fails at once, after its run was opened
    runs = _runs(tmp_path / "mlflow.db", "shard")
    assert [r.info.status for r in runs] == ["FAILED"]
    with pytest.raises(KeyboardInterrupt):
        with tracking.stage_run("shard", cfg):
            raise KeyboardInterrupt
    assert _runs(tmp_path / "mlflow.db", "shard")[-1].info.status == "KILLED"


HOLD = textwrap.dedent("""
    import sys, time
    from bakgrasp.config import compose, settings
    from bakgrasp.pipeline.tracking import stage_run
    cfg = settings(compose(sys.argv[1:]))
    with stage_run("evaluate", cfg):
        print("open", flush=True)
        time.sleep(120)
""")


def test_a_run_left_running_by_a_killed_process_is_marked_killed_next_time(tmp_path, clean_env):
    script = tmp_path / "hold.py"
    script.write_text(HOLD)
    over = [*base(tmp_path), "tracking.enabled=true"]
    proc = subprocess.Popen(
        [sys.executable, str(script), *over], cwd=ROOT, env=clean_env, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "open"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _runs(tmp_path / "mlflow.db", "evaluate")[0].info.status == "RUNNING"
    cfg = settings(compose(over, root=ROOT))
    with tracking.stage_run("evaluate", cfg):
        pass
    statuses = [r.info.status for r in _runs(tmp_path / "mlflow.db", "evaluate")]
    assert statuses == ["KILLED", "FINISHED"]
