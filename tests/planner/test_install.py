"""The planner as a lab installs it: a wheel built from this checkout, installed into a fresh venv, run
from a folder outside any project — no checkout, no BAKGRASP_ROOT; the configuration is the package's."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv holding the wheel; the locked dependencies come from this environment (no index here)."""
    tmp = tmp_path_factory.mktemp("install")
    run = lambda *a: subprocess.run([str(x) for x in a], check=True, capture_output=True, text=True, timeout=600)
    src = tmp / "checkout"  # what a source build reads, copied: the build writes build/ beside it
    shutil.copytree(ROOT / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, src / name)
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp / "dist", src)
    wheel = next((tmp / "dist").glob("bakgrasp-*.whl"))
    venv = tmp / "venv"
    run(sys._base_executable, "-m", "venv", "--without-pip", venv)
    py = venv / "bin" / "python"
    site = Path(run(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip())
    # the dependencies' folder as a plain path entry: its .pth files (this checkout's editable bakgrasp) are
    # not processed, so `import bakgrasp` can only find the wheel's
    (site / "locked_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index", wheel)
    return venv


def _bakgrasp(venv: Path, cwd: Path, *args) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("BAKGRASP_ROOT", "BAKGRASP_MODEL", "PYTHONPATH")}
    return subprocess.run(
        [str(venv / "bin" / "bakgrasp"), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


def test_the_installed_planner_runs_from_any_folder(installed, tiny_model, mallet_obj, tmp_path):
    where = subprocess.run(
        [str(installed / "bin" / "python"), "-c", "import bakgrasp.config as c; print(c.PACKAGED_CONF)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(installed) and (Path(where) / "config.yaml").is_file()
    assert _bakgrasp(installed, tmp_path, "--version").stdout.startswith("bakgrasp, version ")
    no_model = _bakgrasp(installed, tmp_path, "score", mallet_obj, "--task", "pound")
    assert no_model.returncode == 2 and "BAKGRASP_MODEL" in no_model.stderr and "Traceback" not in no_model.stderr
    scored = _bakgrasp(
        installed, tmp_path, "score", mallet_obj, "--task", "pound", "--top", "3", "--json", "--model", tiny_model
    )
    assert scored.returncode == 0, scored.stderr
    assert len(json.loads(scored.stdout)["grasps"]) == 3
    s = tmp_path / "s.json"
    new = _bakgrasp(
        installed,
        tmp_path,
        "session",
        "new",
        s,
        "--mesh",
        mallet_obj,
        "--task",
        "pound",
        "--trials",
        "4",
        "--model",
        tiny_model,
    )
    assert new.returncode == 0, new.stderr
    asked = _bakgrasp(installed, tmp_path, "session", "ask", s, "--json")  # the session remembers its model
    assert asked.returncode == 0, asked.stderr
    assert json.loads(asked.stdout)["trial"] == 0
    told = _bakgrasp(installed, tmp_path, "session", "tell", s, "2")
    assert told.returncode == 0 and "trial 1/4 scored 2" in told.stdout, told.stderr
    blob = torch.load(tiny_model, weights_only=True)
    blob["meta"]["params_hash"] = "another"
    torch.save(blob, tmp_path / "other.pt")  # another model under --model: refused by its digest
    other = _bakgrasp(installed, tmp_path, "session", "ask", s, "--model", tmp_path / "other.pt")
    assert other.returncode == 2 and "another model" in other.stderr
