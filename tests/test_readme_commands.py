"""README's commands (and those of the pages it sends people to: docs/usage.md, docs/results.md) as a user
types them, from a fresh shell (no venv on PATH): every stage command's
overrides compose (``--cfg job``: Hydra prints the configuration, nothing runs; a sweep with its first
values), every ``dvc exp run -S`` composes, and the cheap commands run."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


PAGES = ("README.md", "docs/usage.md", "docs/results.md")


def readme_commands() -> list[str]:
    """The shell lines of the pages' code blocks (continuations joined, comments cut)."""
    blocks, block, fence = [], None, False
    for line in "\n".join((ROOT / p).read_text(encoding="utf-8") for p in PAGES).splitlines():
        if line.startswith("```"):
            if fence and block is not None:
                blocks.append("\n".join(block))
            fence, block = not fence, ([] if not fence and line.strip() in ("```bash", "```sh") else None)
        elif block is not None:
            block.append(line)
    lines = []
    for text in blocks:
        for line in text.replace("\\\n", " ").splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                lines.append(line)
    return lines


def _fresh_env() -> dict:
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "BAKGRASP_ROOT", "VIRTUAL_ENV")}
    env["PATH"] = ":".join(p for p in env.get("PATH", "").split(":") if Path(p) != VENV_BIN)
    return env


def _fresh(argv: list[str]) -> subprocess.CompletedProcess:
    """``argv`` run in the repository root from a fresh shell (:func:`_fresh_env`)."""
    return subprocess.run(argv, cwd=ROOT, env=_fresh_env(), capture_output=True, text=True, timeout=300)


STAGES = [c for c in readme_commands() if c.startswith(".venv/bin/python stages/")]
EXPERIMENTS = [c for c in readme_commands() if c.startswith(".venv/bin/dvc exp run")]
COMPOSE = [c.split(" && ")[0] for c in readme_commands() if c.startswith(".venv/bin/python -m bakgrasp.config compose")]


def test_readme_shows_stage_and_experiment_commands():
    assert len(STAGES) >= 5 and len(EXPERIMENTS) >= 3 and len(COMPOSE) >= 3


def test_every_readme_command_names_an_interpreter_a_fresh_shell_has():
    """``python …`` works only in an activated venv: README shows ``.venv/bin/…`` or a make target."""
    bare = [c for c in readme_commands() if re.match(r"(python|dvc|pytest|mlflow)\b", c)]
    assert not bare, bare


@pytest.mark.parametrize("command", COMPOSE)
def test_a_readme_composition_composes(command, tmp_path):
    argv = [a for a in shlex.split(command) if a != "params.yaml"]
    argv = [str(tmp_path / "params.yaml") if a == "--out" else a for a in argv]  # never the project's file
    argv.insert(argv.index(str(tmp_path / "params.yaml")), "--out")
    r = _fresh([str(ROOT / argv[0]), *argv[1:]])
    assert r.returncode == 0 and (tmp_path / "params.yaml").is_file(), f"{command}\n{r.stderr[-1500:]}"


def _first_values(args: list[str]) -> list[str]:
    """A sweep's overrides with their first value (``a=1,2`` → ``a=1``), ``-m`` dropped."""
    out = []
    for a in args:
        if a == "-m":
            continue
        key, sep, value = a.partition("=")
        if sep and "," in value and not value.startswith("["):
            value = value.split(",")[0]
        out.append(f"{key}{sep}{value}")
    return out


@pytest.mark.parametrize("command", STAGES)
def test_a_readme_stage_command_composes(command, tmp_path):
    argv = shlex.split(command)
    args = _first_values(argv[2:])
    r = _fresh([str(ROOT / argv[0]), argv[1], *args, "--cfg", "job"])
    assert r.returncode == 0, f"{command}\n{r.stderr[-1500:]}"
    assert "paths:" in r.stdout


@pytest.mark.parametrize("command", EXPERIMENTS)
def test_a_readme_experiment_composes(command):
    argv = shlex.split(command)
    sets = _first_values([argv[i + 1] for i, a in enumerate(argv) if a == "-S"])  # a queued grid: its first
    r = _fresh([str(VENV_BIN / "python"), "-m", "bakgrasp.config", "compose", *sets])
    assert r.returncode == 0, f"{command}\n{r.stderr[-1500:]}"


@pytest.mark.parametrize("command", [".venv/bin/dvc stage list", ".venv/bin/bakgrasp --help"])
def test_cheap_commands_run_from_a_fresh_shell(command):
    argv = shlex.split(command)
    r = _fresh([str(ROOT / argv[0]), *argv[1:]])
    assert r.returncode == 0, r.stderr[-1500:]
