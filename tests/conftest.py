"""Shared fixtures: real compositions of conf/, shrunk to tiny sizes, writing under tmp_path."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

os.environ.setdefault("DVC_NO_ANALYTICS", "1")
os.environ.setdefault("TQDM_DISABLE", "1")


def pytest_collection_modifyitems(config, items):
    """The slow end-to-end tests first: under pytest-xdist one worker starts on the longest while the other
    takes the rest, instead of the longest starting last and running alone."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True, scope="session")
def hydra_outputs(tmp_path_factory):
    """Hydra's run and sweep folders of every stage a test launches go to a temporary folder
    (conf/config.yaml reads $BAKGRASP_OUTPUTS), not into the repository's outputs/."""
    old = os.environ.get("BAKGRASP_OUTPUTS")
    os.environ["BAKGRASP_OUTPUTS"] = str(tmp_path_factory.mktemp("outputs"))
    yield
    if old is None:
        os.environ.pop("BAKGRASP_OUTPUTS", None)
    else:
        os.environ["BAKGRASP_OUTPUTS"] = old


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread_per_worker():
    """Under pytest-xdist (``make test``: two workers on two cores) each worker's torch keeps to one thread:
    two workers of two threads each slow sharply on two cores."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import torch

        torch.set_num_threads(1)
    yield


@pytest.fixture(autouse=True)
def torch_default_dtype():
    """Every test starts in torch's float32 default and leaves it so (tests/bo/ asks for float64 itself):
    a test that changed the global dtype would change what later tests build."""
    import torch

    torch.set_default_dtype(torch.float32)
    yield
    torch.set_default_dtype(torch.float32)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture
def tiny_overrides(tmp_path: Path) -> list[str]:
    """Overrides that make any stage tiny and keep every file it writes under tmp_path."""
    return [
        f"paths.data={tmp_path / 'data'}",
        f"paths.reports={tmp_path / 'reports'}",
        f"tracking.uri=sqlite:///{tmp_path / 'mlflow.db'}",
        "tracking.enabled=false",  # tests/test_tracking.py turns it on; a fresh sqlite store costs ~2 s
        "executor.workers=1",
    ]


@pytest.fixture
def compose(tiny_overrides):
    from bakgrasp.config import compose as _compose

    def make(*overrides: str):
        return _compose([*tiny_overrides, *overrides], root=ROOT)

    return make


@pytest.fixture
def clean_env(tmp_path: Path) -> dict[str, str]:
    """Environment for subprocesses: no inherited tracking URI, tqdm quiet, the venv first on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "BAKGRASP_ROOT")}
    env["PATH"] = f"{Path(PY).parent}:{env.get('PATH', '')}"
    env["DVC_NO_ANALYTICS"] = "1"
    env["TQDM_DISABLE"] = "1"
    return env
