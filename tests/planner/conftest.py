"""A tiny model (random weights, a small grid: speed does not depend on them), a mesh no fixture in the
suite was made for (a mallet: a box head on a cylinder handle), and a depth image of it on a table."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from bakgrasp.config import defaults
from bakgrasp.model import TOGCNN, save_model

ROOT = Path(__file__).resolve().parents[2]
SMALL_GRID = ["grasp.points=60"]


def mallet() -> trimesh.Trimesh:
    handle = trimesh.creation.cylinder(radius=0.012, height=0.20, sections=24)
    head = trimesh.creation.box((0.09, 0.04, 0.04))
    head.apply_translation([0, 0, 0.11])
    m = trimesh.util.concatenate([handle, head])
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [0, 1, 0]))  # lying along x, head at −x
    m.apply_translation(-m.bounds.mean(0))
    return m


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("planner-model") / "model.pt"
    save_model(path, TOGCNN(defaults().model), {"grasp": defaults(SMALL_GRID).grasp.to_dict(), "params_hash": "tiny"})
    return path


@pytest.fixture(scope="session")
def mallet_obj(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("planner-mesh") / "mallet.obj"
    mallet().export(path)
    return path


@pytest.fixture(scope="session")
def depth_scene(tmp_path_factory) -> dict:
    """The mallet lying on a table, seen by the emulated Kinect: a 16-bit PNG (mm), intrinsics and pose JSON."""
    import open3d as o3d

    from bakgrasp.learn.perceived import depth_on_table
    from bakgrasp.pinhole import camera_pose

    d = tmp_path_factory.mktemp("planner-depth")
    cam = defaults().emulate.camera
    m = mallet()
    m.apply_translation([0.0, 0.0, -m.bounds[0, 2]])  # resting on z = 0
    depth = depth_on_table(m.vertices, m.faces, cam)
    png = d / "depth.png"
    o3d.io.write_image(str(png), o3d.geometry.Image(np.round(depth * 1000).astype(np.uint16)))
    (d / "intrinsics.json").write_text(json.dumps(cam.intrinsics.to_dict()))
    (d / "pose.json").write_text(json.dumps(camera_pose(cam.eye, cam.target).tolist()))
    return {"depth": png, "intrinsics": d / "intrinsics.json", "pose": d / "pose.json", "mesh": m}


def cli(*args, check=True) -> subprocess.CompletedProcess:
    """``bakgrasp ARGS`` in this process (click's CliRunner: the same command, exit status and streams; no
    interpreter and torch import per call).  An exception the command does not turn into its one-line error
    propagates and fails the test, as a traceback would."""
    from click.testing import CliRunner

    from bakgrasp.cli import main

    r = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    ran = subprocess.CompletedProcess(args, r.exit_code, r.stdout, r.stderr)
    if check:
        assert ran.returncode == 0, ran.stderr[-2000:]
    return ran


def cli_process(*args, check=True) -> subprocess.CompletedProcess:
    """``bakgrasp ARGS`` as its own process (what a robot's scripts do: the state must live in the files)."""
    r = subprocess.run(
        [sys.executable, "-m", "bakgrasp.cli", *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    if check:
        assert r.returncode == 0, r.stderr[-2000:]
    return r
