"""Bad input in one place: every case a demanding user hit, each asserting the exit code or error type and
that the message names the key or file. A tiny pipeline (2 categories × 2 objects × 180 grasps) is built
once per session and copied where a test damages it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SMALL = [
    "objects.categories=[mug,knife]",
    "objects.per_category=2",
    "grasp.points=20",
    "sim.label_samples=2000",
    "model.channels=[4,8,8,8]",
    "model.global_dim=16",
    "model.grasp_dim=16",
    "model.hidden=32",
    "model.task_hidden=16",
    "train.epochs=1",
    "train.repeats=1",
    "train.grasps_per_object=32",
    "train.val_grasps=32",
    "train.batch_objects=2",
]


def base(tmp: Path) -> list[str]:
    return [
        f"paths.data={tmp / 'data'}",
        f"paths.reports={tmp / 'reports'}",
        "tracking.enabled=false",
        f"tracking.uri=sqlite:///{tmp / 'mlflow.db'}",
        "executor.workers=1",
        *SMALL,
    ]


@pytest.fixture(scope="session")
def pipeline(tmp_path_factory) -> Path:
    """ingest → simulate → shard → train of the tiny config, once."""
    from bakgrasp.config import compose
    from bakgrasp.pipeline.ingest import run_ingest
    from bakgrasp.pipeline.shard import run_shard
    from bakgrasp.pipeline.simulate import run_simulate
    from bakgrasp.pipeline.train import run_train

    tmp = tmp_path_factory.mktemp("pipeline")
    cfg = compose(base(tmp), root=ROOT)
    for fn in (run_ingest, run_simulate, run_shard, run_train):
        fn(cfg)
    return tmp


@pytest.fixture
def work(pipeline: Path, tmp_path: Path):
    """A private copy of the tiny pipeline's data and a composer writing into it."""
    from bakgrasp.config import compose

    shutil.copytree(pipeline / "data", tmp_path / "data")

    def make(*extra: str):
        return compose([*base(tmp_path), *extra], root=ROOT)

    return tmp_path, make


def run_stage(stage: str, *args: str, env: dict | None = None, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``python stages/<stage>.py args…`` as a user runs it."""
    return subprocess.run(
        [sys.executable, f"stages/{stage}.py", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
