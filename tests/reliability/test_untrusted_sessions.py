"""Session files, model files and planner inputs as untrusted input: every crafted or damaged file is refused
with one line naming it (exit 2 on the command line), before any large array is decoded or any network
built; two tells at once never lose a score; a planner never hands out grasps that failed every check."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from planner.conftest import mallet_obj, tiny_model  # noqa: F401 — the planner tests' fixtures

from bakgrasp.config import defaults
from bakgrasp.errors import BadData, InputError, StaleInput
from bakgrasp.model import TOGCNN, load_model
from bakgrasp.planner import GraspSession, Planner
from bakgrasp.planner.session import parse_score
from bakgrasp.planner.session_file import pack, seal

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def planner(tiny_model) -> Planner:
    return Planner.load(tiny_model)


@pytest.fixture(scope="module")
def told(planner, mallet_obj, tmp_path_factory) -> Path:
    """A session past its first trials (the GP's warm start is in the file)."""
    path = tmp_path_factory.mktemp("trust-session") / "s.json"
    s = GraspSession.start(planner, mallet_obj, "pound", method="bak", seed=1, path=path, trials=6)
    for score in (3, 0, 2.5, 1):
        s.ask()
        s.tell(score)
    s.ask()  # a pending proposal
    return path


def _variant(src: Path, dst: Path, edit, reseal: bool = True) -> Path:
    d = json.loads(src.read_text())
    edit(d)
    if reseal:
        d["digest"] = seal(d)
    dst.write_text(json.dumps(d))
    return dst


def _pool_object(d):
    d["scene"]["pool"] = {"npz": pack(np.arange(3))["npz"][:-8] + "AAAAAAA="}


TAMPERINGS = {
    "no scene": (lambda d: d.pop("scene"), "scene"),
    "no model": (lambda d: d.pop("model"), "model"),
    "huge voxels": (lambda d: d["scene"].__setitem__("voxels", pack(np.zeros((400, 400, 400), bool))), "voxels"),
    "huge mesh": (lambda d: d["scene"].__setitem__("vertices", pack(np.zeros((2_000_000, 3)))), "vertices"),
    "NaN vertex": (lambda d: d["scene"].__setitem__("vertices", pack(np.full((60, 3), np.nan))), "vertices"),
    "face out of range": (lambda d: d["scene"].__setitem__("faces", pack(np.array([[0, 1, 10**6]]))), "faces"),
    "object array": (lambda d: d["scene"].__setitem__("pool", {"npz": "not base64 !"}), "pool"),
    "damaged array": (_pool_object, "pool"),
    "bad GP dtype": (lambda d: next(iter(d["engine"]["gp_state"].values())).__setitem__("dtype", "load"), "dtype"),
    "initial out of range": (lambda d: d.__setitem__("initial", [10**5] * len(d["initial"])), "initial"),
    "negative trial": (lambda d: d["trials"][0].__setitem__("trial", -1), "trial"),
    "trials 1e9": (lambda d: d["settings"].__setitem__("trials", 10**9), "trials"),
    "score edited": (lambda d: d["trials"][0].__setitem__("score", 4.0), "score"),
    "trial dropped": (lambda d: d["trials"].pop(), "trials"),
    "numpy generator": (
        lambda d: d["engine"]["generators"][0][2].__setitem__("bit_generator", "MT19937"),
        "generators",
    ),
    "torch generator": (lambda d: d["engine"]["generators"][0].__setitem__(0, "AAAA"), "state"),
}


@pytest.mark.parametrize("case", list(TAMPERINGS))
def test_a_crafted_session_file_is_refused_naming_the_part(case, told, planner, tmp_path):
    edit, word = TAMPERINGS[case]
    f = _variant(told, tmp_path / "crafted.json", edit)
    with pytest.raises(InputError) as exc:
        GraspSession.load(f, planner)
    msg = str(exc.value)
    assert str(f) in msg and word in msg and "\n" not in msg, msg


@pytest.mark.parametrize(
    "edit", [lambda d: d["trials"][0].__setitem__("score", 4.0), lambda d: d.__setitem__("task", "cut")]
)
def test_a_hand_edit_breaks_the_seal(edit, told, planner, tmp_path):
    f = _variant(told, tmp_path / "edited.json", edit, reseal=False)
    with pytest.raises(BadData, match="digest"):
        GraspSession.load(f, planner)


def test_infinite_values_and_oversized_files_are_refused(told, planner, tmp_path):
    text = told.read_text().replace('"xi1": ', '"xi1": Infinity, "_": ', 1)
    (tmp_path / "inf.json").write_text(text)
    with pytest.raises(BadData, match="non-finite"):
        GraspSession.load(tmp_path / "inf.json", planner)
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(65 << 20)
    with pytest.raises(BadData, match="at most"):
        GraspSession.load(big, planner)


def test_the_untouched_file_loads_and_continues_identically(told, planner, tmp_path):
    a, b = GraspSession.load(told, planner), GraspSession.load(told, planner)
    assert a.ask().record() == b.ask().record()


def test_a_version_1_file_without_a_digest_still_loads(told, planner, tmp_path):
    def old(d):
        d["version"] = 1
        d.pop("digest")

    f = _variant(told, tmp_path / "v1.json", old, reseal=False)
    s = GraspSession.load(f, planner)
    assert len(s.trials) == 4


def test_a_version_2_file_with_the_old_unset_phi_lengthscale_still_loads(told, planner, tmp_path):
    """Version 2 wrote ``phi_lengthscale: 0`` for "the same as lengthscale"; it reads as null now, and the
    session goes on as the file left it."""

    def old(d):
        d["version"] = 2
        d["settings"]["phi_lengthscale"] = 0.0

    f = _variant(told, tmp_path / "v2.json", old)
    s = GraspSession.load(f, planner)
    assert s.session_settings.phi_lengthscale is None and len(s.trials) == 4
    assert s.ask().record() == GraspSession.load(told, planner).ask().record()


def test_the_command_line_refuses_a_crafted_file_in_one_line(told, tiny_model, tmp_path, clean_env):
    f = _variant(told, tmp_path / "crafted.json", TAMPERINGS["huge voxels"][0])
    from planner.conftest import cli

    r = cli("session", "ask", f, "--model", tiny_model, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "voxels" in r.stderr, r.stderr


def test_two_tells_at_once_lose_no_score(planner, mallet_obj, tiny_model, tmp_path, clean_env):
    """Both processes tell the same pending grasp: one is recorded, the other is refused (exit 2)."""
    path = tmp_path / "s.json"
    GraspSession.start(planner, mallet_obj, "pound", method="bak", seed=0, path=path, trials=4).ask()
    cmd = [sys.executable, "-m", "bakgrasp.cli", "session", "tell", str(path)]
    procs = [
        subprocess.Popen(
            [*cmd, score, "--model", str(tiny_model)],
            cwd=ROOT,
            env=clean_env,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for score in ("2", "-0")
    ]
    outs = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in outs)
    assert codes == [0, 2], outs
    assert any("tell without ask" in err for c, err in outs if c == 2)
    s = GraspSession.load(path, planner)
    assert len(s.trials) == 1 and s.trials[0]["score"] in (2.0, 0.0)


def test_a_session_changed_by_another_process_is_not_overwritten(planner, mallet_obj, tmp_path):
    path = tmp_path / "s.json"
    GraspSession.start(planner, mallet_obj, "pound", method="bak", seed=0, path=path, trials=4).ask()
    a, b = GraspSession.load(path, planner), GraspSession.load(path, planner)
    a.tell(3)
    with pytest.raises(StaleInput, match="another process"):
        b.tell(1)
    assert [t["score"] for t in GraspSession.load(path, planner).trials] == [3.0]


@pytest.mark.parametrize(
    "text,ok",
    [
        ("3", 3.0),
        ("2.5", 2.5),
        ("-0", 0.0),
        (".5", 0.5),
        ("४", None),
        ("1e0", None),
        ("nan", None),
        ("inf", None),
        ("4.5", None),
        ("", None),
    ],
)
def test_scores_are_plain_decimal(text, ok):
    if ok is None:
        with pytest.raises(InputError):
            parse_score(text)
    else:
        assert parse_score(text) == ok and str(parse_score(text)) != "-0.0"


def test_a_mesh_no_grasp_of_which_passes_is_refused_unless_asked(planner, tmp_path):
    """A sphere too large for the gripper's 40 mm fingers: every approach misses."""
    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(subdivisions=3, radius=0.6).export(path)
    with pytest.raises(InputError, match="none of the"):
        planner.rank(path, "pour")
    r = planner.rank(path, "pour", unchecked=True)
    assert len(r) and not any(rec["checked"] for rec in r.records())
    with pytest.raises(InputError, match="none of the"):
        GraspSession.start(planner, path, "pour", trials=4)


def test_the_planner_bounds_mesh_faces_and_refuses_nan_vertices(tmp_path):
    from bakgrasp.planner.observation import MAX_MESH_FACES, MeshObservation

    dense = trimesh.creation.icosphere(subdivisions=7, radius=0.05)
    assert len(dense.faces) > MAX_MESH_FACES
    dense.export(tmp_path / "dense.ply")
    with pytest.raises(InputError, match="faces: the planner takes at most"):
        MeshObservation(tmp_path / "dense.ply").load()
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    v = box.vertices.copy()
    v[0] = np.nan
    (tmp_path / "nan.obj").write_text(
        "".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces)
    )
    with pytest.raises(InputError, match="1 of 8 vertices are NaN"):
        MeshObservation(tmp_path / "nan.obj").load()


def test_a_model_file_is_checked_before_its_network_is_built(tmp_path):
    cfg = defaults().model
    blob = {"state_dict": TOGCNN(cfg).state_dict(), "config": {**cfg.to_dict(), "hidden": 20000}, "meta": {}}
    torch.save(blob, tmp_path / "wide.pt")
    with pytest.raises(BadData, match="hidden"):
        load_model(tmp_path / "wide.pt")
    blob["config"] = {**cfg.to_dict(), "hidden": 4000}  # within bounds, but not these weights
    torch.save(blob, tmp_path / "other.pt")
    with pytest.raises(BadData, match="the architecture needs"):
        load_model(tmp_path / "other.pt")


class _Payload:
    def __reduce__(self):
        return (os.system, (f"touch {os.environ.get('BAKGRASP_PWNED', '/tmp/bakgrasp-pwned')}",))


def test_a_pickle_payload_in_a_model_file_never_runs(tmp_path, monkeypatch):
    marker = tmp_path / "pwned"
    monkeypatch.setenv("BAKGRASP_PWNED", str(marker))
    for i, blob in enumerate([_Payload(), {"state_dict": _Payload(), "config": {}}, {"meta": _Payload()}]):
        torch.save(blob, tmp_path / f"evil{i}.pt")
        with pytest.raises(BadData):
            load_model(tmp_path / f"evil{i}.pt")
    assert not marker.exists()


def test_make_ui_binds_the_loopback_address():
    ui = next(line for line in (ROOT / "Makefile").read_text().splitlines() if "mlflow ui" in line)
    assert "--host 127.0.0.1" in ui
