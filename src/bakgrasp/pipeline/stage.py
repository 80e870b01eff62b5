"""A stage's entry, checks and reuse keys.

Two ways into a stage, one code path (:func:`stage_main`):

* ``dvc repro`` runs ``python stages/<stage>.py`` without arguments → the stage reads ``params.yaml``
  (what DVC tracks; DVC's Hydra composition wrote it from ``conf/``).
* by hand with Hydra overrides, ``python stages/<stage>.py objects.per_category=2`` or with ``-m`` for a
  multirun sweep → ``@hydra.main`` composes ``conf/`` with the overrides.

Both hand the same kind of ``DictConfig`` to the same stage function.  Reuse keys: :func:`section_hash` of
the settings that make an output and :func:`code_fingerprint` of the code that makes it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import logging
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from ..config import CONFIG_NAME, compose, config_dir, known_keys, load_params, repo_root, settings
from ..errors import ConfigError, InputError
from ..settings import Section

UNHASHED = ("paths",)  # where the files go: never part of what made them


def section_hash(cfg: Any, keys: Iterable[str], extra: Any = None) -> str:
    """A short stable hash of the named config sections (what made an output), for resumable outputs; a
    stage passes the keys it reads, and :data:`UNHASHED` ones are left out."""
    cfg = settings(cfg)
    payload = {k: _plain(cfg.section(k)) for k in keys if k not in UNHASHED}
    if extra is not None:
        payload["__extra__"] = extra
    blob = json.dumps(payload, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def provenance(cfg: Any, keys: Iterable[str], seeds: Any, precision: str) -> dict[str, Any]:
    """What a report came from: the git commit (and whether the code under src/ and stages/ differed from
    it), the hash of the resolved config sections that made it (:func:`section_hash`, their names beside
    it), its seeds, the numerical precision, the command and the machine."""
    keys = [k for k in keys if k not in UNHASHED]
    commit, dirty = None, None
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        git = ["git", "-C", str(repo_root())]
        commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10).stdout.strip()
        status = subprocess.run(
            [*git, "status", "--porcelain", "--untracked-files=no", "--", "src", "stages"],
            capture_output=True,
            text=True,
            timeout=30,
        )  # the code only: a stage rewrites its committed outputs while it runs, the config is hashed
        dirty = bool(status.stdout.strip())
    return {
        "commit": commit or None,
        "dirty": dirty,
        "config_hash": section_hash(cfg, keys),
        "config_sections": keys,
        "seeds": seeds,
        "precision": precision,
        "command": shlex.join(sys.argv),
        "machine": {"cpu": _cpu_name(), "cores": os.cpu_count(), "python": platform.python_version()},
    }


def _cpu_name() -> str:
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _plain(v: Any) -> Any:
    return v.to_dict() if isinstance(v, Section) else v


def code_fingerprint(*relpaths: str) -> str:
    """Hash of the package sources under ``relpaths`` (relative to ``src/bakgrasp``): outputs made by other
    code are not reused by a resumed run, even when the params are the same."""
    pkg = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for rel in relpaths:
        p = pkg / rel
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(f.relative_to(pkg).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def stage_main(stage: str, fn: "Callable[[Any], Any] | str") -> None:
    """Entry point of ``stages/<stage>.py``: no arguments → ``params.yaml``; arguments → Hydra (``-m`` ok).

    ``fn`` is the stage's function or its ``"module:function"`` path, imported only once the arguments are
    read (``--help`` and shell completion stay fast: no torch).  The configuration is validated
    (:func:`settings`) before the stage does any work; a bad value, an unknown key or a missing input ends
    the process with one message naming the key or file."""
    if isinstance(fn, str):
        fn = _lazy(fn)
    root = repo_root()
    args = sys.argv[1:]
    if args == ["--params"] or not args:
        _run_checked(stage, fn, lambda: settings(load_params(root / "params.yaml"), where="params.yaml"))
        return
    if args[0] == "--params" and len(args) == 2:
        _run_checked(stage, fn, lambda: settings(load_params(args[1]), where=args[1]))
        return

    if not any(a.startswith("hydra.job.name=") for a in args):
        # else Hydra names the job after this module; beside the other overrides (argparse takes them as one
        # run of positionals: after an option such as --cfg job, none more)
        at = next((i for i, a in enumerate(sys.argv[1:], 1) if "=" in a and not a.startswith("-")), len(sys.argv))
        sys.argv.insert(at, f"hydra.job.name={stage}")
    unknown = unknown_override_keys(args, root)
    if unknown:  # Hydra would say "not in struct" and exit 1: say it as the schema does, exit 2
        sys.stderr.write(f"{stage}: error: invalid overrides:\n  " + "\n  ".join(unknown) + "\n")
        raise SystemExit(2)
    # conf/config.yaml's run and sweep folders: time to the microsecond and this process's id, so that
    # sweeps launched together never share one
    OmegaConf.register_new_resolver("bakgrasp_pid", lambda: os.getpid(), replace=True)

    @hydra.main(config_path=str(config_dir(root)), config_name=CONFIG_NAME, version_base=None)
    def _main(cfg: DictConfig) -> Any:
        _sweep_paths(cfg, stage)
        objective = _pop(cfg, "optimized_metric")  # an hparams_search config names the number to return
        report = _run_checked(stage, fn, lambda: settings(cfg, where="the composition of conf/ with the overrides"))
        return report if objective is None else _objective(report, objective, stage)

    _main()


def _lazy(path: str) -> Callable[[Any], Any]:
    """``"package.module:function"`` as a function that imports it when first called."""

    def call(cfg: Any) -> Any:
        module, name = path.split(":")
        return getattr(importlib.import_module(module), name)(cfg)

    return call


def unknown_override_keys(args: list[str], root: Path | None = None) -> list[str]:
    """One line per override of a key ``conf/`` does not have (``train.lrr=0.1``), naming what its section
    takes; ``+key=…`` (an addition the schema then judges), ``~key``, config groups and ``hydra.*`` pass."""
    conf = config_dir(root)
    try:
        parsed = OverridesParser.create().parse_overrides([a for a in args if not a.startswith("-")])
    except HydraException:
        return []  # a syntax error: Hydra reports it
    plain = [
        o
        for o in parsed
        if o.package is None and not o.is_add() and not o.is_delete() and not o.key_or_group.startswith("hydra")
    ]
    groups = [
        o.input_line for o in plain if (conf / o.key_or_group.replace(".", "/")).is_dir() and not o.is_sweep_override()
    ]
    keys = [o.key_or_group for o in plain if not (conf / o.key_or_group.replace(".", "/")).is_dir()]
    if not keys:
        return []
    try:
        base = OmegaConf.to_container(compose(groups, root), resolve=False)
    except Exception:  # noqa: BLE001 — a composition Hydra itself will refuse, with its own message
        return []
    missing = [k for k in keys if OmegaConf.select(OmegaConf.create(base), k, default=_ABSENT) is _ABSENT]
    return [f"{k}: unknown key; {known_keys(k.split('.')[:-1], base)}" for k in missing]


_ABSENT = object()


def _pop(cfg: DictConfig, key: str) -> Any:
    if key not in cfg:
        return None
    with open_dict(cfg):
        return cfg.pop(key)


def _objective(report: Any, dotted: str, stage: str) -> float:
    """The number a sweeper optimises: ``report[dotted]`` (e.g. ``validation.MAP`` of the train report)."""
    node = report
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(
                f"optimized_metric {dotted!r}: the {stage} stage's report has no {part!r} "
                f"(it has {sorted(node) if isinstance(node, dict) else type(node).__name__})"
            )
        node = node[part]
    return float(node)


def _stage_logging() -> None:
    """The package's INFO lines (each stage's summary) on stderr when nothing configured logging — under
    ``dvc repro`` and ``--params``; Hydra runs configure their own (root handlers present).
    ``BAKGRASP_LOG_LEVEL`` (debug | info | warning | error) turns it up or down, e.g. ``warning`` for quiet."""
    level = os.environ.get("BAKGRASP_LOG_LEVEL", "info").upper()
    if level not in ("DEBUG", "INFO", "WARNING", "ERROR"):
        raise SystemExit(f"BAKGRASP_LOG_LEVEL={level.lower()!r}: use debug, info, warning or error")
    pkg = logging.getLogger("bakgrasp")
    pkg.setLevel(level)
    if logging.getLogger().handlers or pkg.handlers:
        return
    h = logging.StreamHandler(sys.stderr)
    h.setFormatter(logging.Formatter("%(message)s"))
    pkg.addHandler(h)


def _run_checked(stage: str, fn: Callable[[Any], Any], load: Callable[[], Any]) -> Any:
    """Run the stage; input errors (config, missing or corrupt files) and write failures (OSError) exit with
    status 2 and one message; after success, stale temporary files of killed runs are removed."""
    _stage_logging()
    started = time.time()
    try:
        cfg = load()
        check_writable(cfg)
        report = fn(cfg)
    except Exception as exc:  # noqa: BLE001 — sorted below: input and write errors are the user's, the rest bugs
        cause = _user_error(exc)
        if cause is None:
            raise
        sys.stderr.write(f"{stage}: error: {_one_line(cause)}\n")
        raise SystemExit(2) from None
    remove_stale_tmp([cfg.paths.data, cfg.paths.reports], started)
    return report


def _user_error(exc: BaseException) -> BaseException | None:
    """The input or write error (InputError, OSError: a full disk, a file-size limit, a path that is a file)
    behind ``exc`` — itself, or the cause of a work unit that failed with one — else None (a bug)."""
    seen = 0
    while exc is not None and seen < 4:
        if isinstance(exc, (InputError, OSError)):
            return exc
        exc, seen = exc.__cause__, seen + 1
    return None


def _one_line(exc: BaseException) -> str:
    """An input error's own message (a configuration's lists one problem a line); an OSError's first line
    with its type."""
    if isinstance(exc, InputError):
        return str(exc)
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


def check_writable(cfg: Any) -> None:
    """``paths.data`` and ``paths.reports`` are folders this process can write (made when missing), checked
    before a stage does any work: a path that is a file, or a read-only or full disk, fails now, not after
    an hour of simulation."""
    for key in ("data", "reports"):
        folder = Path(getattr(cfg.paths, key))
        if folder.exists() and not folder.is_dir():
            raise ConfigError(f"paths.{key}={folder}: is a file, not a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-check.", suffix=".tmp") as f:
                f.write(b"x")
                f.flush()
        except OSError as exc:
            raise ConfigError(f"paths.{key}={folder}: not writable ({exc.strerror or exc})") from None


def remove_stale_tmp(folders: Iterable[str | Path], before: float) -> None:
    """After a successful stage: the temporary files (``.name.*.tmp``) a killed earlier run left under
    ``folders`` — only those older than this run, so a concurrent writer's are kept."""
    for folder in folders:
        root = Path(folder)
        if not root.is_dir():
            continue
        for tmp in root.rglob(".*.tmp"):
            with contextlib.suppress(OSError):
                if tmp.is_file() and tmp.stat().st_mtime < before:
                    tmp.unlink()


def _sweep_paths(cfg: DictConfig, stage: str) -> None:
    """In a multirun each job writes its data and reports into its own folder (``<sweep dir>/<job>/data``,
    ``…/reports``) and reads its inputs from ``paths.data`` — the pipeline's ``data/``, or the folder the
    user names: the stage's ``data/…`` deps in dvc.yaml are linked into the job's data folder, so the
    pipeline's outputs are never written by a sweep."""
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN:
        return
    pipeline = Path(cfg.paths.data)
    pipeline = pipeline if pipeline.is_absolute() else repo_root() / pipeline
    job = Path(hc.runtime.output_dir)
    cfg.paths.data, cfg.paths.reports = str(job / "data"), str(job / "reports")
    link_inputs(stage, pipeline, job / "data")


def stage_inputs(stage: str, root: Path | None = None) -> list[str]:
    """The stage's inputs under ``data/`` as dvc.yaml declares them (paths relative to ``data/``)."""

    spec = yaml.safe_load((root or repo_root()).joinpath("dvc.yaml").read_text())
    deps = spec.get("stages", {}).get(stage, {}).get("deps", [])
    return [d[len("data/") :] for d in deps if isinstance(d, str) and d.startswith("data/")]


def link_inputs(stage: str, pipeline: Path, job_data: Path) -> None:
    """Symlink each of the stage's inputs from the pipeline's data folder into a job's."""
    for rel in stage_inputs(stage):
        src, dst = pipeline / rel, job_data / rel
        if not src.exists():
            logging.getLogger(__name__).warning(
                "sweep: %s has no %s (run `dvc repro` up to the stage that makes it first)", pipeline, rel
            )
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        if not dst.exists() and not dst.is_symlink():
            dst.symlink_to(src.resolve(), target_is_directory=src.is_dir())
