"""Configuration: ``conf/`` (Hydra) is the source of truth, ``params.yaml`` its composition.

:func:`compose` composes ``conf/`` with Hydra overrides as DVC does; :func:`settings` validates a composition
against :class:`bakgrasp.schema.Config` (every error names the key); :func:`defaults` is ``conf/``'s
validated composition, where the planner and tests get a section's defaults.

``python -m bakgrasp.config compose [overrides…] --out params.yaml`` writes the composition exactly as
``dvc exp run -S`` does (it calls DVC's own ``compose_and_dump``), which is how ``make repro
PROFILE=paper`` switches profile.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any, Iterable

import yaml
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf
from pydantic import ValidationError

from .errors import ConfigError  # ConfigError re-exported: the error of a bad configuration
from .io import atomic_path
from .schema import Config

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


PACKAGED_CONF = Path(__file__).resolve().parent / "conf"  # the project's conf/ is a link to it


def config_dir(root: Path | None = None) -> Path:
    """The project's ``conf/`` (``root``, else :func:`repo_root`'s); outside a project — an installed
    planner run from any folder — the package's own copy (the same files: ``conf/`` links to it)."""
    conf = (root or repo_root()) / "conf"
    return conf if (conf / f"{CONFIG_NAME}.yaml").is_file() or root is not None else PACKAGED_CONF


def in_project(start: str | os.PathLike | None = None) -> Path | None:
    """The bakgrasp project around ``start`` (default: the current folder; ``$BAKGRASP_ROOT`` wins), or None."""
    root = repo_root(start)
    return root if (root / "conf" / f"{CONFIG_NAME}.yaml").is_file() else None


def compose(overrides: Iterable[str] = (), root: Path | None = None) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides, resolved, as DVC does (version_base=None)."""
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(str(config_dir(root)), version_base=None):
        cfg = hydra_compose(config_name=CONFIG_NAME, overrides=list(overrides))
    OmegaConf.resolve(cfg)
    return cfg


def compose_to_file(out: Path, overrides: Iterable[str] = (), root: Path | None = None) -> None:
    """Write the composition to ``out`` byte-for-byte as ``dvc exp run -S`` would."""
    # lazy: DVC takes ~1 s to import; only writing params.yaml needs it
    from dvc.utils.hydra import compose_and_dump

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
        return f"{key}: unknown key (value {err['input']!r}); {known_keys(loc[:-1], data)}"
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


def known_keys(parent: list[str], data: dict) -> str:
    """What the section at ``parent`` takes (for a union: the branch whose fields the given keys fit)."""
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
