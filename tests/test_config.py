import subprocess
import sys

import pytest
import yaml

from bakgrasp import config
from bakgrasp.pipeline.stage import provenance, section_hash


def test_committed_params_equal_the_composition_of_conf(root, tmp_path):
    out = tmp_path / "params.yaml"
    config.compose_to_file(out, [], root=root)
    assert out.read_text() == (root / "params.yaml").read_text(), (
        "params.yaml drifted from conf/: run `python -m bakgrasp.config compose --out params.yaml`"
    )


def test_profiles_change_the_scale(root):
    quick = config.compose([], root=root)
    paper = config.compose(["profile=paper"], root=root)
    assert quick.profile.name == "quick" and paper.profile.name == "paper"
    assert paper.objects.total == 605
    assert paper.objects.per_category * 13 >= 605
    assert quick.objects.per_category >= 2


def test_command_line_override_beats_the_profile(root):
    cfg = config.compose(["profile=paper", "objects.per_category=3"], root=root)
    assert cfg.objects.per_category == 3


def test_load_params_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="params.yaml"):
        config.load_params(tmp_path / "params.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="bad.yaml"):
        config.load_params(bad)
    evil = tmp_path / "evil.yaml"
    evil.write_text("x: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(yaml.constructor.ConstructorError):
        config.load_params(evil)


def test_section_hash_follows_the_sections(root):
    a = config.compose([], root=root)
    b = config.compose(["objects.per_category=9"], root=root)
    assert section_hash(a, ["voxel"]) == section_hash(b, ["voxel"])
    assert section_hash(a, ["objects"]) != section_hash(b, ["objects"])


def test_where_the_files_go_is_never_hashed(root):
    """A stage passes the keys it reads, ``paths`` among them; the hash and the provenance leave it out, so
    a run into another folder keeps its reuse and its config hash."""
    a = config.compose([], root=root)
    b = config.compose(["paths.data=/elsewhere/data", "paths.reports=/elsewhere/reports"], root=root)
    assert section_hash(a, ["shard", "paths"]) == section_hash(b, ["shard", "paths"]) == section_hash(a, ["shard"])
    pa, pb = provenance(a, ("shard", "paths"), {}, "float64"), provenance(b, ("shard", "paths"), {}, "float64")
    assert pa["config_sections"] == ["shard"] and pa["config_hash"] == pb["config_hash"]
    c = config.compose(["shard.seed=12345"], root=root)
    assert provenance(c, ("shard", "paths"), {}, "float64")["config_hash"] != pa["config_hash"]


def test_compose_cli_prints_yaml(root, clean_env):
    out = subprocess.run(
        [sys.executable, "-m", "bakgrasp.config", "compose", "voxel.resolution=32"],
        cwd=root,
        env=clean_env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert yaml.safe_load(out)["voxel"]["resolution"] == 32


def test_stage_help_lists_only_choosable_options(root, clean_env):
    """A stage's Hydra ``--help`` lists each group's real options; the object sources' shared keys
    (``conf/objects_base.yaml``) are no choice and are not listed."""
    out = subprocess.run(
        [sys.executable, "stages/ingest.py", "--help"],
        cwd=root,
        env=clean_env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    groups = dict(line.split(": ", 1) for line in out.splitlines() if line.startswith("objects: "))
    assert groups["objects"].split(", ") == ["files", "procedural", "shapenet"]
    assert "_base," not in out and "_base\n" not in out


def test_each_stage_declares_in_dvc_yaml_exactly_the_keys_its_module_reads(root):
    import yaml

    from bakgrasp.pipeline.bo_bench import PARAMS as BO
    from bakgrasp.pipeline.emulate import PARAMS as EM
    from bakgrasp.pipeline.evaluate import PARAMS as EV
    from bakgrasp.pipeline.ingest import PARAMS as ING
    from bakgrasp.pipeline.ingest import SOURCES_PARAMS as SRC
    from bakgrasp.pipeline.shard import PARAMS as SH
    from bakgrasp.pipeline.simulate import PARAMS as SIM
    from bakgrasp.pipeline.train import PARAMS as TR

    stages = yaml.safe_load((root / "dvc.yaml").read_text())["stages"]
    want = dict(sources=SRC, ingest=ING, simulate=SIM, shard=SH, train=TR, evaluate=EV, bo_bench=BO, emulate=EM)
    assert set(stages) == set(want)
    for name, keys in want.items():
        assert stages[name]["params"] == list(keys), name
    # emulate's sessions set their own trials/n_init: of bo it reads the engine's settings, not the bench's
    assert not {"bo", "bo.runs", "bo.methods", "bo.trials", "bo.phi_study"} & set(EM)
