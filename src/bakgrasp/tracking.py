"""MLflow tracking: one experiment per stage, the stage's params logged, sweeps grouped under a parent run.

Tracking URI, first found wins: ``$MLFLOW_TRACKING_URI``; ``tracking.uri`` in the config;
``sqlite:///<repo>/mlflow.db`` (MLflow 3 refuses the old ``./mlruns`` file store by default).
SQLite locks under parallel writers, so :func:`ensure_store` creates and migrates the database once,
before any fan-out. ``tracking.enabled: false`` turns logging off (runs become no-ops).

A Hydra multirun is grouped by :class:`MlflowSweepCallback` (declared in ``conf/config.yaml``): it opens
a parent run when the sweep starts and writes its id into the sweep folder; every job's stage run is a
child of it (tag ``mlflow.parentRunId``), so the MLflow UI shows the sweep as one expandable row.
"""
from __future__ import annotations

import contextlib
import logging
import os
import subprocess
from pathlib import Path
from typing import Any, Iterator, Mapping

from omegaconf import DictConfig, OmegaConf

from .config import repo_root

log = logging.getLogger(__name__)
PARENT_ENV = "BAKGRASP_MLFLOW_PARENT_RUN_ID"
PARENT_FILE = "mlflow_parent_run_id"


def tracking_uri(cfg: DictConfig | None = None) -> str:
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    uri = OmegaConf.select(cfg, "tracking.uri", default=None) if cfg is not None else None
    if uri:
        return str(uri)
    return f"sqlite:///{repo_root() / 'mlflow.db'}"


def enabled(cfg: DictConfig | None) -> bool:
    return bool(OmegaConf.select(cfg, "tracking.enabled", default=True)) if cfg is not None else True


def ensure_store(uri: str) -> None:
    """Create/migrate the tracking store now (in this process), so parallel writers later find it ready."""
    import mlflow

    if uri.startswith("sqlite:///"):
        Path(uri[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    mlflow.set_tracking_uri(uri)
    mlflow.MlflowClient(uri).search_experiments(max_results=1)


def experiment_name(cfg: DictConfig | None, stage: str) -> str:
    prefix = OmegaConf.select(cfg, "tracking.experiment_prefix", default="bakgrasp") if cfg is not None else "bakgrasp"
    return f"{prefix}/{stage}"


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'a': {'b': 1}} → {'a.b': 1}; lists become their string form (MLflow params are strings)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True,
                              text=True, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _parent_run_id() -> str | None:
    env = os.environ.get(PARENT_ENV)
    if env:
        return env
    try:  # inside a Hydra multirun job: the callback left the parent id in the sweep folder
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            hc = HydraConfig.get()
            f = Path(hc.sweep.dir) / PARENT_FILE
            if f.is_file():
                return f.read_text().strip() or None
    except Exception:  # noqa: BLE001 — no Hydra context: not a sweep
        return None
    return None


class StageRun:
    """Handle given to a stage: log metrics/artifacts; every call is a no-op when tracking is off."""

    def __init__(self, run: Any | None):
        self.run = run

    @property
    def run_id(self) -> str | None:
        return self.run.info.run_id if self.run is not None else None

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        if self.run is None:
            return
        import mlflow

        clean = {k: float(v) for k, v in flatten(metrics).items() if isinstance(v, (int, float))}
        if clean:
            mlflow.log_metrics(clean, step=step)

    def log_artifact(self, path: str | os.PathLike, artifact_path: str | None = None) -> None:
        if self.run is None or not Path(path).exists():
            return
        import mlflow

        if Path(path).is_dir():
            mlflow.log_artifacts(str(path), artifact_path=artifact_path)
        else:
            mlflow.log_artifact(str(path), artifact_path=artifact_path)

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        if self.run is None:
            return
        import mlflow

        mlflow.set_tags({k: str(v) for k, v in tags.items()})


@contextlib.contextmanager
def stage_run(stage: str, cfg: DictConfig, params_keys: tuple[str, ...] | None = None) -> Iterator[StageRun]:
    """An MLflow run in experiment ``<prefix>/<stage>`` with the stage's params; child of a sweep's parent."""
    if not enabled(cfg):
        yield StageRun(None)
        return
    import mlflow

    uri = tracking_uri(cfg)
    ensure_store(uri)
    mlflow.set_experiment(experiment_name(cfg, stage))
    container = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(container, dict)
    if params_keys is not None:
        container = {k: container[k] for k in params_keys if k in container}
    params = {k: str(v)[:6000] for k, v in flatten(container).items()}
    parent = _parent_run_id()
    tags = {"bakgrasp.stage": stage, "bakgrasp.profile": OmegaConf.select(cfg, "profile.name", default="")}
    commit = _git_commit()
    if commit:
        tags["mlflow.source.git.commit"] = commit
    with mlflow.start_run(run_name=stage, parent_run_id=parent, nested=parent is not None, tags=tags) as run:
        items = list(params.items())
        for i in range(0, len(items), 100):  # MLflow's batch limit
            mlflow.log_params(dict(items[i:i + 100]))
        yield StageRun(run)


try:
    from hydra.experimental.callback import Callback as _HydraCallback
except ImportError:  # pragma: no cover - hydra is a pinned dependency
    _HydraCallback = object  # type: ignore[assignment,misc]


class MlflowSweepCallback(_HydraCallback):
    """Hydra callback: a parent MLflow run per multirun, its id left in the sweep folder for the jobs."""

    def __init__(self) -> None:
        self._run_id: str | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if not enabled(config):
            return
        import mlflow

        hc = config.hydra  # HydraConfig is not set yet at this point; the config carries its node
        uri = tracking_uri(config)
        ensure_store(uri)  # before the launcher fans out
        client = mlflow.MlflowClient(uri)
        name = experiment_name(config, hc.job.name)  # the stage script's name
        exp = client.get_experiment_by_name(name)
        exp_id = exp.experiment_id if exp else client.create_experiment(name)
        overrides = " ".join(OmegaConf.to_container(hc.overrides.task, resolve=False))  # as typed
        run = client.create_run(exp_id, run_name=f"sweep: {overrides}"[:250],
                                tags={"bakgrasp.sweep": "true", "bakgrasp.overrides": overrides[:5000],
                                      "bakgrasp.stage": hc.job.name})
        self._run_id = run.info.run_id
        sweep_dir = Path(hc.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / PARENT_FILE).write_text(self._run_id)
        os.environ[PARENT_ENV] = self._run_id

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self._run_id is None:
            return
        import mlflow

        mlflow.MlflowClient(tracking_uri(config)).set_terminated(self._run_id, "FINISHED")
        os.environ.pop(PARENT_ENV, None)
