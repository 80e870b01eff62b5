"""Configuration: every bad value is refused before any work, naming the full key, the value and what is
allowed; unknown keys are refused everywhere; defaults live in conf/ only; compose writes what DVC writes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from bakgrasp import config
from bakgrasp.config import ConfigError, compose, settings
from bakgrasp.pipeline.stage import section_hash

from .conftest import ROOT, base, run_stage


@pytest.mark.parametrize(
    "stage, override, key, output",
    [
        ("train", "train.epochs=-3", "train.epochs=-3", "data/model/model.pt"),
        ("bo_bench", "bo.runs=0", "bo.runs=0", "reports/bo/summary.json"),
        ("simulate", "+sim.nonexistent=1", "sim.nonexistent: unknown key", "data/grasps"),
        ("train", "train.lrr=0.1", "train.lrr: unknown key; train takes: epochs", "data/model/model.pt"),  # no "+"
        ("bo_bench", "bo.runz=1,2", "bo.runz: unknown key", "reports/bo/summary.json"),  # in a sweep too
    ],
)
def test_a_stage_refuses_a_bad_value_before_any_work(stage, override, key, output, tmp_path, clean_env):
    r = run_stage(stage, *base(tmp_path), override, env=clean_env)
    assert r.returncode == 2, r.stderr[-2000:]
    assert key in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / output).exists(), "nothing was written"


@pytest.mark.parametrize(
    "override, message",
    [
        ("objects.per_category=abc", "objects.per_category='abc': Input should be a valid integer"),
        ("objects.per_category=-1", "objects.per_category=-1: Input should be greater than 0"),
        (
            "objects.per_category=1.7",
            "objects.per_category=1.7: Input should be a valid integer, got a number with a fractional part",
        ),
        ("grasp.points=0", "grasp.points=0: Input should be greater than 0"),
        ("train.lr=fast", "train.lr='fast': Input should be a valid number"),
        ("train.rotation=z", "train.rotation='z': Input should be 'vertical', 'so3' or 'none'"),
        ("shard.fractions=[0.5,0.5,0.5]", "train/val/test fractions must sum to 1"),
        ("objects.categories=[mug,chair]", "objects.categories[1]='chair': 'chair' is not a catalog category"),
        ("emulate.camera.dropout=2", "emulate.camera.dropout=2: Input should be less than or equal to 1"),
        ("+emulate.cell.armbase=[0,0,0]", "emulate.cell.armbase: unknown key"),
        ("+train.epoch=3", "train.epoch: unknown key"),
        ("+colour=red", "colour: unknown key"),
        ("gripper.stroke=0.04", "gripper.stroke=0.04 must be at most half of gripper.opening=0.05"),
        ("emulate.experiments.n_init=20", "n_init=20 exceeds trials=10"),
    ],
)
def test_every_bad_value_names_its_key_value_and_what_is_allowed(override, message):
    with pytest.raises(ConfigError) as exc:
        settings(compose([override], root=ROOT))
    assert message in str(exc.value)


def test_an_unknown_key_lists_what_the_section_takes():
    with pytest.raises(ConfigError, match=r"sim\.nonexistent: unknown key \(value 1\); sim takes: seed, pad_grid"):
        settings(compose(["+sim.nonexistent=1"], root=ROOT))


def test_no_schema_holds_a_default_so_conf_is_the_only_source():
    from pydantic import BaseModel

    from bakgrasp import schema

    models = [m for m in vars(schema).values() if isinstance(m, type) and issubclass(m, BaseModel)]
    assert len(models) > 25
    with_defaults = [f"{m.__name__}.{k}" for m in models for k, f in m.model_fields.items() if not f.is_required()]
    assert with_defaults == []


def test_configuration_reaches_code_one_way():
    """No module reads a raw config node (OmegaConf.select, from_config/from_dict copies, cfg.get)."""
    src = ROOT / "src" / "bakgrasp"
    # the loader and the stage entry; Hydra's callback gets a raw config
    allowed = {"config.py", "stage.py", "tracking.py"}
    offenders = []
    for f in src.rglob("*.py"):
        text = f.read_text()
        if f.name not in allowed and re.search(
            r"OmegaConf\.select|def from_config|def from_dict|settings_from\(", text
        ):
            offenders.append(str(f.relative_to(src)))
    assert offenders == []


def test_compose_writes_what_dvc_writes_and_off_stays_a_string(tmp_path):
    from dvc.utils.hydra import compose_and_dump

    ours, theirs = tmp_path / "params.yaml", tmp_path / "dvc.yaml"
    over = ["objects=files", f"objects.root={tmp_path}"]
    config.compose_to_file(ours, over, root=ROOT)
    compose_and_dump(theirs, str(ROOT / "conf"), None, "config", str(ROOT), over)
    assert ours.read_bytes() == theirs.read_bytes()
    assert "off" in yaml.safe_load(ours.read_text())["objects"]["extensions"]
    assert settings(config.load_params(ours)).objects.extensions == ("obj", "off", "stl", "ply")


def test_params_yaml_with_a_bad_key_is_refused_naming_the_file(tmp_path, clean_env):
    p = tmp_path / "params.yaml"
    config.compose_to_file(p, base(tmp_path), root=ROOT)
    p.write_text(p.read_text().replace("  points: 20\n", "  points: 20\n  pionts: 30\n"))
    r = run_stage("simulate", "--params", str(p), env=clean_env)
    assert r.returncode == 2 and str(p) in r.stderr and "grasp.pionts: unknown key" in r.stderr


def test_the_validated_config_is_what_the_stages_hash_and_log(tmp_path):
    cfg = settings(compose(base(tmp_path), root=ROOT))
    assert section_hash(cfg, ["sim"]) == section_hash(compose(base(tmp_path), root=ROOT), ["sim"])
    assert Path(cfg.paths.data) == tmp_path / "data"
    assert cfg.to_dict()["grasp"]["rolls"] == [0.0, 0.7853981633974483, 1.5707963267948966]


def test_a_stage_run_from_params_yaml_prints_its_summary(tmp_path, clean_env):
    """Under `dvc repro` (params.yaml, no Hydra) the stage's summary line still reaches the console."""
    p = tmp_path / "params.yaml"
    config.compose_to_file(p, base(tmp_path), root=ROOT)
    r = run_stage("sources", "--params", str(p), env=clean_env)
    assert r.returncode == 0 and "sources: " in r.stderr and "inputs" in r.stderr, r.stderr[-500:]
