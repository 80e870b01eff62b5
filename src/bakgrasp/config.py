"""Configuration: ``conf/`` (Hydra) is the source of truth, ``params.yaml`` its composition.

Two ways into a stage, one code path (:func:`stage_main`):

* ``dvc repro`` runs ``python stages/<stage>.py`` without arguments → the stage reads ``params.yaml``
  (what DVC tracks; DVC's Hydra composition wrote it from ``conf/``).
* by hand with Hydra overrides, ``python stages/<stage>.py objects.per_category=2`` or with ``-m`` for a
  multirun sweep → ``@hydra.main`` composes ``conf/`` with the overrides.

Both hand the same kind of ``DictConfig`` to the same library function.

``python -m bakgrasp.config compose [overrides…] --out params.yaml`` writes the composition exactly as
``dvc exp run -S`` does (it calls DVC's own ``compose_and_dump``), which is how ``make repro
PROFILE=paper`` switches profile.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import yaml
from omegaconf import DictConfig, OmegaConf, open_dict

from .errors import ConfigError, InputError  # ConfigError re-exported: the error of a bad configuration

CONFIG_NAME = "config"


def repo_root(start: str | os.PathLike | None = None) -> Path:
    """The project root: ``$BAKGRASP_ROOT``, else the nearest folder upward holding ``dvc.yaml`` and ``conf/``."""
    env = os.environ.get("BAKGRASP_ROOT")
    if env:
        return Path(env).resolve()
    here = Path(start or os.getcwd()).resolve()
    for d in (here, *here.parents):
        if (d / "conf" / f"{CONFIG_NAME}.yaml").is_file():
            return d
    return here


def config_dir(root: Path | None = None) -> Path:
    return (root or repo_root()) / "conf"


def compose(overrides: Iterable[str] = (), root: Path | None = None) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides, resolved, as DVC does (version_base=None)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(str(config_dir(root)), version_base=None):
        cfg = hydra_compose(config_name=CONFIG_NAME, overrides=list(overrides))
    OmegaConf.resolve(cfg)
    return cfg


def compose_to_file(out: Path, overrides: Iterable[str] = (), root: Path | None = None) -> None:
    """Write the composition to ``out`` byte-for-byte as ``dvc exp run -S`` would."""
    from dvc.utils.hydra import compose_and_dump

    from .io import atomic_path

    root = root or repo_root()
    # the temporary file keeps the target's suffix: DVC picks its dumper by suffix, and only the .yaml one
    # quotes YAML 1.1 words (a bare `off` would read back as false)
    with atomic_path(out, suffix=Path(out).suffix) as tmp:
        compose_and_dump(tmp, str(config_dir(root)), None, CONFIG_NAME, str(root), list(overrides))


def load_params(path: str | os.PathLike) -> DictConfig:
    """Read a params file (``yaml.safe_load``) into a DictConfig; errors name the file."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: params file not found (run `make repro` or compose it from conf/)")
    with p.open("r", encoding="utf-8") as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping at the top level, got {type(data).__name__}")
    return OmegaConf.create(data)


def settings(cfg: "DictConfig | dict | Any", where: str = "the configuration") -> Any:
    """The validated, typed :class:`bakgrasp.schema.Config` of a composition (``params.yaml`` or Hydra's).

    Idempotent (a ``Config`` is returned as it is).  Raises :class:`ConfigError` naming every key that is
    unknown, of the wrong type or out of range, with its value and what is allowed."""
    from pydantic import ValidationError

    from .schema import Config

    if isinstance(cfg, Config):
        return cfg
    data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level, got {type(data).__name__}")
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        lines = [_explain(e, data) for e in exc.errors(include_url=False)]
        raise ConfigError(f"invalid configuration in {where}:\n  " + "\n  ".join(dict.fromkeys(lines))) from None


_UNION_TAGS = {"procedural", "files", "shapenet", "local", "ray"}


def _explain(err: dict, data: dict) -> str:
    """One line per pydantic error: ``key=value: what is wrong``."""
    loc = [str(p) for p in err["loc"]]
    # pydantic puts the discriminator's value (objects.files…) and union branch names into the path
    loc = [p for i, p in enumerate(loc) if not (i > 0 and p in _UNION_TAGS and loc[0] in ("objects", "executor"))]
    loc = [
        p
        for p in loc
        if not p.startswith(("literal[", "tuple[", "function-after[", "constrained-"))
        and p not in ("float", "int", "str")
    ]
    key = "".join(f"[{p}]" if p.isdigit() else f".{p}" for p in loc).lstrip(".") or "(top level)"
    kind, msg = err["type"], err["msg"]
    if kind == "extra_forbidden":
        return f"{key}: unknown key (value {err['input']!r}); {_known_keys(loc[:-1], data)}"
    if kind == "missing":
        return f"{key}: missing (add it to conf/, or compose params.yaml again)"
    value = err.get("input")
    msg = msg.removeprefix("Value error, ")
    if kind == "string_type" and isinstance(value, bool):
        msg += " (YAML reads a bare yes/no/on/off as a boolean: quote it)"
    return f"{key}={value!r}: {msg}"


def _models(ann: Any) -> list[Any]:
    """The pydantic models a field annotation can hold (through Optional, Union and Annotated)."""
    if hasattr(ann, "model_fields"):
        return [ann]
    return [m for a in getattr(ann, "__args__", ()) for m in _models(a)]


def _known_keys(parent: list[str], data: dict) -> str:
    """What the section at ``parent`` takes (for a union: the branch whose fields the given keys fit)."""
    from .schema import Config

    model: Any = Config
    node: Any = data
    for p in parent:
        field = getattr(model, "model_fields", {}).get(p)
        fits = _models(field.annotation) if field is not None else []
        if not fits:
            return "see conf/ for the keys"
        node = node.get(p, {}) if isinstance(node, dict) else {}
        given = set(node) if isinstance(node, dict) else set()
        model = max(fits, key=lambda m: len(given & set(m.model_fields)))
    where = ".".join(parent) or "the top level"
    return f"{where} takes: {', '.join(model.model_fields)}"


def defaults(overrides: Iterable[str] = ()) -> Any:
    """The validated composition of ``conf/`` (with Hydra ``overrides``): where code and tests that need a
    section's defaults get them (``defaults().gripper``), since the models themselves hold none."""
    key = tuple(overrides)
    if key not in _DEFAULTS:
        _DEFAULTS[key] = settings(compose(key), where="conf/")
    return _DEFAULTS[key]


_DEFAULTS: dict[tuple[str, ...], Any] = {}


def section_hash(cfg: Any, keys: Iterable[str], extra: Any = None) -> str:
    """A short stable hash of the named config sections (what made an output), for resumable outputs."""
    cfg = settings(cfg)
    payload = {k: _plain(cfg.section(k)) for k in keys}
    if extra is not None:
        payload["__extra__"] = extra
    blob = json.dumps(payload, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _plain(v: Any) -> Any:
    from .settings import Section

    return v.to_dict() if isinstance(v, Section) else v


def code_fingerprint(*relpaths: str) -> str:
    """Hash of the package sources under ``relpaths`` (relative to ``src/bakgrasp``): outputs made by other
    code are not reused by a resumed run, even when the params are the same."""
    pkg = Path(__file__).resolve().parent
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
    import hydra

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
        import importlib

        module, name = path.split(":")
        return getattr(importlib.import_module(module), name)(cfg)

    return call


def unknown_override_keys(args: list[str], root: Path | None = None) -> list[str]:
    """One line per override of a key ``conf/`` does not have (``train.lrr=0.1``), naming what its section
    takes; ``+key=…`` (an addition the schema then judges), ``~key``, config groups and ``hydra.*`` pass."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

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
    return [f"{k}: unknown key; {_known_keys(k.split('.')[:-1], base)}" for k in missing]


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
    import logging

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
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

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
    import yaml

    spec = yaml.safe_load((root or repo_root()).joinpath("dvc.yaml").read_text())
    deps = spec.get("stages", {}).get(stage, {}).get("deps", [])
    return [d[len("data/") :] for d in deps if isinstance(d, str) and d.startswith("data/")]


def link_inputs(stage: str, pipeline: Path, job_data: Path) -> None:
    """Symlink each of the stage's inputs from the pipeline's data folder into a job's."""
    import logging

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


def _cli(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bakgrasp.config", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compose", help="compose conf/ with overrides (as dvc exp run -S does)")
    c.add_argument("overrides", nargs="*")
    c.add_argument("--out", default=None, help="file to write (default: print to stdout)")
    a = ap.parse_args(argv)
    if a.cmd == "compose":
        if a.out:
            compose_to_file(Path(a.out), a.overrides)
        else:
            sys.stdout.write(OmegaConf.to_yaml(compose(a.overrides)))
    return 0


if __name__ == "__main__":
    raise SystemExit(_cli())
