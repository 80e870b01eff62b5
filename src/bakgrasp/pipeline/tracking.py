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
import hashlib
import json
import logging
import os
import signal
import socket
import sqlite3
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Iterator, Mapping

from filelock import FileLock
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from ..config import repo_root
from ..errors import InputError
from ..io import file_sha
from ..schema import Tracking

log = logging.getLogger(__name__)
PARENT_ENV = "BAKGRASP_MLFLOW_PARENT_RUN_ID"
PARENT_FILE = "mlflow_parent_run_id"
SWEEP_KEYS_FILE = "mlflow_sweep_keys"  # the keys a multirun varies: its jobs' run names show only those


def _mlflow() -> Any:
    """MLflow, imported on first use: it takes ~2 s, and a stage with tracking off never needs it."""
    import mlflow  # lazy: see above

    return mlflow


def _tracking(cfg: Any) -> Any:
    """The tracking section of a typed config or of a raw one (Hydra's callbacks get raw ones)."""
    if cfg is None:
        return None
    if isinstance(cfg, DictConfig):
        node = OmegaConf.select(cfg, "tracking", default=None)
        return None if node is None else Tracking.model_validate(OmegaConf.to_container(node, resolve=True))
    return cfg.tracking


_SET_HERE: set[str] = set()  # URIs this process gave mlflow.set_tracking_uri, which exports them to the env


def tracking_uri(cfg: Any = None) -> str:
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env and env not in _SET_HERE:  # the user's, not one MLflow exported after an earlier stage here
        return env
    t = _tracking(cfg)
    if t is not None and t.uri:
        return str(t.uri)
    return f"sqlite:///{repo_root() / 'mlflow.db'}"


def enabled(cfg: Any) -> bool:
    t = _tracking(cfg)
    return True if t is None else t.enabled


def ensure_store(uri: str) -> None:
    """Create/migrate the tracking store now, under a file lock beside a SQLite database, so that two
    processes starting on a fresh store never race through MLflow's schema migration (alembic's "Online
    migration expected to match one row"), and parallel writers later find it ready."""
    mlflow = _mlflow()

    for name in ("mlflow.store.db.utils", "alembic"):  # "Creating initial MLflow database tables…" at INFO
        logging.getLogger(name).setLevel(logging.WARNING)
    if uri.startswith("sqlite:///"):
        db = Path(uri[len("sqlite:///") :])
        db.parent.mkdir(parents=True, exist_ok=True)

        with FileLock(str(db) + ".lock", timeout=120):
            if not db.exists():
                _create_sqlite_store(db)
            _set_uri(uri)
            _open_store(uri, db)
            relocate_store(db)
        return
    _set_uri(uri)
    mlflow.MlflowClient(uri).search_experiments(max_results=1)


def _create_sqlite_store(db: Path) -> None:
    """A new SQLite store made and migrated in a temporary file, then renamed into place: a creation that
    fails (a full disk, a kill) leaves no half-made ``mlflow.db`` behind, only a temporary file the next
    creation removes."""
    mlflow = _mlflow()

    for old in db.parent.glob(f".{db.name}.*.tmp"):
        old.unlink(missing_ok=True)
    tmp = db.parent / f".{db.name}.{os.getpid()}.tmp"
    try:
        mlflow.MlflowClient(f"sqlite:///{tmp}").search_experiments(max_results=1)
        os.replace(tmp, db)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _open_store(uri: str, db: Path) -> None:
    """Open (and migrate) the store.  A half-made one — an interrupted migration (a full disk, a kill) —
    is repaired with a message: alembic's leftover ``_alembic_tmp_*`` tables are dropped and the migration
    retried; a store that still fails and holds no runs is moved aside (``mlflow.db.broken-<time>``) and
    made anew.  One that holds runs is never touched: the error names the file."""
    mlflow = _mlflow()

    def attempt() -> Exception | None:
        try:
            mlflow.MlflowClient(uri).search_experiments(max_results=1)
            return None
        except Exception as exc:  # noqa: BLE001 — sqlalchemy/alembic errors of a damaged store
            _forget_engines(uri)  # MLflow caches an engine per URI: the next attempt must open the file anew
            return exc

    log = logging.getLogger(__name__)
    exc = attempt()
    if exc is not None and "_alembic_tmp_" in str(exc):
        log.warning("%s: removed %s left by an interrupted migration; migrating again", db, _drop_alembic_tmp(db))
        exc = attempt()
    if exc is None:
        return
    if _runs_in(db):
        raise InputError(
            f"{db}: the MLflow store cannot be opened ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0][:160]}); it holds runs, so it is left as it is"
        ) from None
    aside = db.with_name(f"{db.name}.broken-{time.strftime('%Y%m%d-%H%M%S')}")
    os.replace(db, aside)
    log.warning(
        "%s was half-made (%s) and held no runs: moved to %s, a new store made",
        db,
        str(exc).splitlines()[0][:120],
        aside.name,
    )
    _create_sqlite_store(db)
    exc = attempt()
    if exc is not None:
        raise InputError(
            f"{db}: the MLflow store cannot be created ({type(exc).__name__}: {str(exc).splitlines()[0][:160]})"
        ) from None


ARTIFACTS = "mlartifacts"


def relocate_store(db: Path) -> list[str]:
    """Point a moved or copied SQLite store at the artifacts beside it.  MLflow records absolute
    ``file://…/mlartifacts/…`` locations: after the project folder moves, its models would not load, and a
    copy's new runs would write into the original's folder.  Every text value starting with an
    ``…/mlartifacts`` prefix other than this store's (``<db folder>/mlartifacts``) is rewritten to it, with
    a message; returns the prefixes moved."""
    here = (db.parent / ARTIFACTS).resolve().as_uri()
    marker = f"/{ARTIFACTS}/"
    with contextlib.closing(sqlite3.connect(db)) as con, con:
        locations = [r[0] for r in con.execute("SELECT artifact_location FROM experiments")]
        old = {
            loc[: loc.index(marker) + len(marker) - 1]
            for loc in locations
            if loc and loc.startswith("file://") and marker in loc
        } - {here}
        if not old:
            return []
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        for prefix in sorted(old):
            for table in tables:
                for col in con.execute(f'PRAGMA table_info("{table}")').fetchall():
                    if "CHAR" in col[2].upper() or "TEXT" in col[2].upper():
                        con.execute(
                            f'UPDATE "{table}" SET "{col[1]}" = ? || substr("{col[1]}", ?) '
                            f'WHERE substr("{col[1]}", 1, ?) = ?',
                            (here, len(prefix) + 1, len(prefix), prefix),
                        )
    logging.getLogger(__name__).warning(
        "%s: the store was moved or copied; its artifact locations now point at %s (were %s)",
        db,
        here,
        ", ".join(sorted(old)),
    )
    return sorted(old)


def _forget_engines(uri: str) -> None:
    # lazy: MLflow takes ~2 s to import; only tracked runs need it
    from mlflow.store.model_registry.sqlalchemy_store import SqlAlchemyStore as RegistryStore
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    for cls in (SqlAlchemyStore, RegistryStore):
        engine = getattr(cls, "_engine_map", {}).pop(uri, None)
        if engine is not None:
            engine.dispose()


def _drop_alembic_tmp(db: Path) -> str:
    with contextlib.closing(sqlite3.connect(db)) as con, con:
        names = [
            r[0]
            for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")
            if r[0].startswith("_alembic_tmp_")
        ]
        for name in names:
            con.execute(f'DROP TABLE "{name}"')
    return ", ".join(names)


def _runs_in(db: Path) -> bool:
    """Whether a (possibly damaged) SQLite store holds any run: unreadable counts as yes (leave it)."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as con:
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            return "runs" in tables and con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] > 0
    except sqlite3.Error:
        return True


def _set_uri(uri: str) -> None:
    mlflow = _mlflow()

    _SET_HERE.add(uri)
    mlflow.set_tracking_uri(uri)


def artifact_location(uri: str, experiment: str) -> str | None:
    """Artifacts beside a SQLite store (``<db folder>/mlartifacts/<experiment>``), not in the working
    directory's ``./mlruns`` (MLflow's default): a test's store and its artifacts live and go together."""
    if not uri.startswith("sqlite:///"):
        return None
    folder = Path(uri[len("sqlite:///") :]).parent / ARTIFACTS / experiment.replace("/", "__")
    return folder.resolve().as_uri()


def use_experiment(uri: str, name: str) -> str:
    """The id of experiment ``name`` (created with its artifacts beside the store), made active."""
    mlflow = _mlflow()

    client = mlflow.MlflowClient(uri)
    exp = client.get_experiment_by_name(name)
    if exp is None:
        try:
            exp_id = client.create_experiment(name, artifact_location=artifact_location(uri, name))
        except Exception:  # noqa: BLE001 — created meanwhile by a parallel stage
            exp_id = client.get_experiment_by_name(name).experiment_id
    else:
        exp_id = exp.experiment_id
    mlflow.set_experiment(experiment_id=exp_id)
    return exp_id


def experiment_name(cfg: Any, stage: str) -> str:
    t = _tracking(cfg)
    return f"{t.experiment_prefix if t is not None else 'bakgrasp'}/{stage}"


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


def stage_params(cfg: Any, keys: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The flat params a stage reads: ``keys`` (sections or dotted keys, as dvc.yaml declares them), or the
    whole config."""
    if keys is None:
        return flatten(cfg.to_dict())
    out: dict[str, Any] = {}
    for k in keys:
        v = cfg.section(k)
        v = v.to_dict() if hasattr(v, "to_dict") else v
        out.update(flatten(v, k + ".") if isinstance(v, Mapping) else {k: v})
    return out


MODEL_TAG = "bakgrasp.model_sha256"
UPSTREAM_TAG = "bakgrasp.upstream.train_run_id"


def run_tags(stage: str, cfg: Any, params: Mapping[str, Any]) -> dict[str, str]:
    """Tags every stage run carries: stage, profile, the hash of the params it read, the DVC experiment
    (``dvc exp run`` sets ``DVC_EXP_NAME``/``DVC_EXP_BASELINE_REV`` for the stages it runs), the git commit,
    and this process (so a killed run can be found and closed)."""
    tags = {
        "bakgrasp.stage": stage,
        "bakgrasp.profile": cfg.profile.name,
        "bakgrasp.pid": str(os.getpid()),
        "bakgrasp.host": socket.gethostname(),
        "bakgrasp.params_hash": hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode()).hexdigest()[
            :16
        ],
    }
    for env, tag in (("DVC_EXP_NAME", "dvc.exp_name"), ("DVC_EXP_BASELINE_REV", "dvc.exp_baseline_rev")):
        if os.environ.get(env):
            tags[tag] = os.environ[env]
    commit = _git_commit()
    if commit:
        tags["mlflow.source.git.commit"] = commit
    return tags


def run_name(stage: str) -> str:
    """``<stage>``; in a DVC experiment ``<stage> · <exp name>``; in a Hydra multirun job ``<stage>: <its
    overrides>`` (so a sweep's jobs are told apart in the UI)."""
    name = stage
    if os.environ.get("DVC_EXP_NAME"):
        name = f"{stage} · {os.environ['DVC_EXP_NAME']}"
    try:
        hc = HydraConfig.get() if HydraConfig.initialized() else None
        if hc is not None and hc.mode == RunMode.MULTIRUN:
            f = Path(hc.sweep.dir) / SWEEP_KEYS_FILE
            swept = set(f.read_text().split()) if f.is_file() else None
            over = " ".join(
                short_override(o)
                for o in hc.overrides.task
                if not o.startswith("hydra.") and (swept is None or o.split("=", 1)[0].lstrip("+~") in swept)
            )
            name = f"{stage}: {over}" if over else name
    except Exception:  # noqa: BLE001 — no Hydra context
        pass
    return name[:250]


def short_override(override: str) -> str:
    """``key=value`` with a float value at 4 significant digits (Optuna proposes 0.0012345678901234567)."""
    key, sep, value = override.partition("=")
    try:
        number = float(value)
    except ValueError:
        return override
    return f"{key}{sep}{number:.4g}" if sep and ("." in value or "e" in value.lower()) else override


def in_sweep() -> bool:
    """Whether this process runs a Hydra multirun job (a sweep or an Optuna search)."""
    try:
        return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
    except Exception:  # noqa: BLE001 — no Hydra context
        return False


def _git_commit() -> str | None:
    try:
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
    except (OSError, subprocess.SubprocessError):
        return None


def _parent_run_id() -> str | None:
    env = os.environ.get(PARENT_ENV)
    if env:
        return env
    try:  # inside a Hydra multirun job: the callback left the parent id in the sweep folder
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
        mlflow = _mlflow()

        clean = {k: float(v) for k, v in flatten(metrics).items() if isinstance(v, (int, float))}
        if clean:
            mlflow.log_metrics(clean, step=step)

    def log_artifact(self, path: str | os.PathLike, artifact_path: str | None = None) -> None:
        if self.run is None or not Path(path).exists():
            return
        mlflow = _mlflow()

        if Path(path).is_dir():
            mlflow.log_artifacts(str(path), artifact_path=artifact_path)
        else:
            mlflow.log_artifact(str(path), artifact_path=artifact_path)

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        if self.run is None:
            return
        mlflow = _mlflow()

        mlflow.set_tags({k: str(v) for k, v in tags.items()})

    def mark_model(self, path: str | os.PathLike) -> None:
        """Tag this (train) run with the content hash of the model file it wrote."""
        self.set_tags({MODEL_TAG: file_sha(path)})

    def link_model(self, path: str | os.PathLike, cfg: Any) -> str | None:
        """Tag this run with the model file's hash and the id of the train run that wrote that very file
        (``bakgrasp.upstream.train_run_id``; the latest such run): lineage from content, not from order."""
        if self.run is None:
            return None
        mlflow = _mlflow()

        sha = file_sha(path)
        tags = {f"bakgrasp.input.{Path(path).name}": sha}
        client = mlflow.MlflowClient(tracking_uri(cfg))
        exp = client.get_experiment_by_name(experiment_name(cfg, "train"))
        found = None
        if exp is not None:
            runs = client.search_runs(
                [exp.experiment_id],
                f"tags.`{MODEL_TAG}` = '{sha}'",
                order_by=["attributes.start_time DESC"],
                max_results=1,
            )
            if runs:
                found = runs[0].info.run_id
                tags[UPSTREAM_TAG] = found
        self.set_tags(tags)
        return found


@contextlib.contextmanager
def stage_run(stage: str, cfg: Any, params_keys: tuple[str, ...] | None = None) -> Iterator[StageRun]:
    """An MLflow run in experiment ``<prefix>/<stage>`` with the stage's params; child of a sweep's parent.

    Opened before the stage's work, so a crash leaves a trace: an exception marks it FAILED, an interrupt
    (Ctrl-C, SIGTERM) KILLED; a run left RUNNING by a process that was killed outright (SIGKILL) is marked
    KILLED by the next start of the same stage on the same host (its pid is a tag of the run)."""
    if not enabled(cfg):
        with _terminate_as_interrupt():
            yield StageRun(None)
        return
    mlflow = _mlflow()

    uri = tracking_uri(cfg)
    ensure_store(uri)
    exp_id = use_experiment(uri, experiment_name(cfg, stage))
    _reap_dead_runs(mlflow.MlflowClient(uri), exp_id)
    params = {k: str(v)[:6000] for k, v in stage_params(cfg, params_keys).items()}
    parent = _parent_run_id()
    run = mlflow.start_run(
        run_name=run_name(stage), parent_run_id=parent, nested=parent is not None, tags=run_tags(stage, cfg, params)
    )
    status = "FINISHED"
    try:
        items = list(params.items())
        for i in range(0, len(items), 100):  # MLflow's batch limit
            mlflow.log_params(dict(items[i : i + 100]))
        with _terminate_as_interrupt():
            yield StageRun(run)
    except (KeyboardInterrupt, _Terminated):
        status = "KILLED"
        raise
    except BaseException:
        status = "FAILED"
        raise
    finally:
        mlflow.end_run(status)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so the stage's run is closed (KILLED) and temporary files removed."""


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):  # noqa: ARG001
        raise _Terminated(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _reap_dead_runs(client: Any, experiment_id: str) -> None:
    """Mark KILLED the runs of this experiment left RUNNING by processes of this host that no longer exist."""
    host = socket.gethostname()
    try:
        runs = client.search_runs([experiment_id], "attributes.status = 'RUNNING'", max_results=200)
    except Exception:  # noqa: BLE001 — tracking must never stop a stage
        return
    for r in runs:
        pid = r.data.tags.get("bakgrasp.pid")
        if r.data.tags.get("bakgrasp.host") != host or not pid or not pid.isdigit() or _alive(int(pid)):
            continue
        client.set_terminated(r.info.run_id, "KILLED")
        log.info("tracking: run %s of a process that died (pid %s) marked KILLED", r.info.run_id, pid)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
        mlflow = _mlflow()

        hc = config.hydra  # HydraConfig is not set yet at this point; the config carries its node
        uri = tracking_uri(config)
        ensure_store(uri)  # before the launcher fans out
        client = mlflow.MlflowClient(uri)
        exp_id = use_experiment(uri, experiment_name(config, hc.job.name))  # the stage script's name
        overrides = " ".join(OmegaConf.to_container(hc.overrides.task, resolve=False))  # as typed
        run = client.create_run(
            exp_id,
            run_name=f"sweep: {overrides}"[:250],
            tags={"bakgrasp.sweep": "true", "bakgrasp.overrides": overrides[:5000], "bakgrasp.stage": hc.job.name},
        )
        self._run_id = run.info.run_id
        sweep_dir = Path(hc.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / PARENT_FILE).write_text(self._run_id)
        (sweep_dir / SWEEP_KEYS_FILE).write_text("\n".join(swept_keys(config)))
        os.environ[PARENT_ENV] = self._run_id

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self._run_id is None:
            return
        mlflow = _mlflow()

        client = mlflow.MlflowClient(tracking_uri(config))
        t = _tracking(config)
        best = record_best(client, self._run_id, t.best_metric, t.best_mode) if t is not None else None
        if best is not None:
            log.info("sweep: best job %s (%s = %.4f)", best[1], t.best_metric, best[2])
        client.set_terminated(self._run_id, "FINISHED")
        os.environ.pop(PARENT_ENV, None)


def swept_keys(config: DictConfig) -> list[str]:
    """The keys a multirun varies: sweep overrides on the command line (``a=1,2``, ``range(…)``) and an
    Optuna sweeper's ``params``."""
    raw = OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
    keys = [o.key_or_group for o in OverridesParser.create().parse_overrides(raw) if o.is_sweep_override()]
    params = OmegaConf.select(config, "hydra.sweeper.params", default=None)
    if params:
        keys += [str(k) for k in params]
    return keys


def record_best(client: Any, parent_id: str, metric: str, mode: str) -> tuple[str, str, float] | None:
    """On a sweep's parent run: the best child by ``metric`` (tags ``bakgrasp.best_run_id``,
    ``bakgrasp.best_job``; metric ``best_<metric>``); None when no child logged it."""
    parent = client.get_run(parent_id)
    runs = client.search_runs(
        [parent.info.experiment_id], f"tags.`mlflow.parentRunId` = '{parent_id}'", max_results=1000
    )
    scored = [(r.data.metrics[metric], r) for r in runs if metric in r.data.metrics]
    if not scored:
        return None
    value, run = (max if mode == "max" else min)(scored, key=lambda x: x[0])
    name = run.data.tags.get("mlflow.runName", run.info.run_id)
    client.set_tag(parent_id, "bakgrasp.best_run_id", run.info.run_id)
    client.set_tag(parent_id, "bakgrasp.best_job", name)
    client.log_metric(parent_id, f"best_{metric}", value)
    return run.info.run_id, name, value
