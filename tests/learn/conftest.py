"""A tiny dataset (3 categories × 3 objects × 360 grasps), built once for the learning tests."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY_MODEL = (
    "model.channels=[4,8,8,8]",
    "model.global_dim=16",
    "model.grasp_dim=16",
    "model.hidden=32",
    "model.task_hidden=16",
)
TINY_TRAIN = (
    "train.epochs=3",
    "train.repeats=1",
    "train.grasps_per_object=64",
    "train.val_grasps=64",
    "train.batch_objects=2",
    "train.patience=10",
)


def overrides(base: Path) -> list[str]:
    return [
        f"paths.data={base / 'data'}",
        f"paths.reports={base / 'reports'}",
        "tracking.enabled=false",
        f"tracking.uri=sqlite:///{base / 'mlflow.db'}",
        "executor.workers=1",
        "objects.categories=[mug,hammer,knife]",
        "objects.per_category=3",
        "grasp.points=40",
        "sim.label_samples=2000",
        *TINY_MODEL,
        *TINY_TRAIN,
    ]


@pytest.fixture(scope="session")
def dataset(tmp_path_factory) -> Path:
    from bakgrasp.config import compose
    from bakgrasp.pipeline.ingest import run_ingest
    from bakgrasp.pipeline.shard import run_shard
    from bakgrasp.pipeline.simulate import run_simulate

    base = tmp_path_factory.mktemp("learn")
    cfg = compose(overrides(base), root=ROOT)
    run_ingest(cfg)
    run_simulate(cfg)
    run_shard(cfg)
    return base


@pytest.fixture
def learn_cfg(dataset, tmp_path):
    """A composition reading the shared dataset, writing model and reports under tmp_path."""
    import shutil

    from bakgrasp.config import compose

    (tmp_path / "data").mkdir()
    for sub in ("shards",):
        shutil.copytree(dataset / "data" / sub, tmp_path / "data" / sub)

    def make(*extra: str):
        return compose(
            [*overrides(dataset), f"paths.data={tmp_path / 'data'}", f"paths.reports={tmp_path / 'reports'}", *extra],
            root=ROOT,
        )

    return make


@pytest.fixture
def tiny_net_overrides() -> list[str]:
    """The tiny network and training overrides (for subprocess runs of the train stage)."""
    return [*TINY_MODEL, *TINY_TRAIN]
