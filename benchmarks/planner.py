"""Planner speed: ranking 4,500 candidates of a mesh file and of a depth image, end to end.

    python benchmarks/planner.py [--model data/model/model.pt] [--repeats 3]

Mesh: a procedural mug written as OBJ, ``Planner.rank(path, "pour")`` — reading the file, voxels, the
kinematic approach of 4,500 candidates on the mesh, TOG-CNN scores, the top-10.  Depth: the same mug on
a table rendered by the emulated Kinect (640 × 480, noisy), ``Planner.rank(DepthObservation(...))`` —
back-projection, table plane and object cluster (open3d), height-field mesh, then the same.  The
fastest of ``--repeats`` after one warm-up (a shared VM's timings wander).  The weights are the trained
model when it has a grasp space, else random ones of the same size (speed does not depend on them).
Goals: mesh ≤ 1 s, depth ≤ 2 s.

Cold against warm (#32): the ``bakgrasp`` command run afresh (``--help``; ``score`` of a 10k-face mesh;
``session ask`` / ``tell``: each pays the imports and the model load) beside the warm service
(``bakgrasp serve`` on 127.0.0.1: the same requests over HTTP once it runs).  Goals: cold ``--help`` ≤ 0.5 s,
warm ``score`` of the 10k-face mesh ≤ 1.5 s, warm ``ask`` / ``tell`` ≤ 1 s (the slowest BO trial's).
A mesh with more than ``planner.screen_faces`` faces is screened (its candidates approached on a decimated
copy, the ranked ones again on the mesh): the 10k-face mesh ranked in-process screened beside exact
(``planner.screen_faces=null``), with the top-10 overlap and the screen's keep precision and recall against
the mesh's.  Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from bakgrasp.config import defaults
from bakgrasp.errors import InputError
from bakgrasp.model import TOGCNN, save_model
from bakgrasp.objects.ingest import procedural_record
from bakgrasp.planner import DepthObservation, Planner
from bakgrasp.planner.perception import decimate
from bakgrasp.planner.service import spawn


def _model(path: str, tmp: Path) -> Path:
    try:
        Planner.load(path)
        return Path(path)
    except InputError:
        torch.manual_seed(0)
        out = tmp / "model.pt"
        save_model(out, TOGCNN(defaults().model), {"grasp": defaults().grasp.to_dict()})
        return out


def _depth_scene(mesh, tmp: Path) -> DepthObservation:
    import open3d as o3d

    from bakgrasp.learn.perceived import depth_on_table
    from bakgrasp.pinhole import camera_pose
    from bakgrasp.sim.camera import add_noise

    cam = defaults().emulate.camera
    v = mesh.vertices - [0, 0, mesh.vertices[:, 2].min()]
    depth = add_noise(depth_on_table(v, mesh.faces, cam), cam, np.random.default_rng(0))
    o3d.io.write_image(str(tmp / "depth.png"), o3d.geometry.Image(np.round(depth * 1000).astype(np.uint16)))
    (tmp / "K.json").write_text(json.dumps(cam.intrinsics.to_dict()))
    (tmp / "T.json").write_text(json.dumps(camera_pose(cam.eye, cam.target).tolist()))
    return DepthObservation(tmp / "depth.png", tmp / "K.json", tmp / "T.json")


def _time(f, repeats: int) -> tuple[float, object]:
    out = f()  # warm-up: imports, first PyBullet client, open3d
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _cli(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "bakgrasp.cli", *args], check=True, capture_output=True, timeout=600)
    return time.perf_counter() - t0


def cold_and_warm(model: Path, mesh_path: Path, tmp: Path, repeats: int) -> dict:
    """The CLI's cold calls beside the warm service's (module docstring)."""
    import requests

    out = {"cold_help_s": min(_cli("--help") for _ in range(repeats))}
    out["cold_score_s"] = _cli("score", str(mesh_path), "--task", "pour", "--json", "--model", str(model))
    proc, url = spawn(model, tmp)
    try:

        def post(path: str, **body) -> float:
            t0 = time.perf_counter()
            requests.post(url + path, json=body, timeout=600).raise_for_status()
            return time.perf_counter() - t0

        post("/score", mesh=mesh_path.name, task="pour")  # warm-up
        out["warm_score_s"] = min(post("/score", mesh=mesh_path.name, task="pour") for _ in range(repeats))
        post("/session/new", file="s.json", mesh=mesh_path.name, task="pour", method="bak", trials=8, force=True)
        asks, tells = [], []
        for _ in range(8):
            asks.append(post("/session/ask", file="s.json"))
            tells.append(post("/session/tell", file="s.json", score=1))
        out["warm_ask_s"], out["warm_tell_s"] = max(asks), max(tells)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    out["cold_ask_s"] = _cli(
        "session", "new", str(tmp / "c.json"), "--mesh", str(mesh_path), "--task", "pour", "--model", str(model)
    )
    out["cold_ask_s"] = _cli("session", "ask", str(tmp / "c.json"), "--model", str(model))
    out["cold_tell_s"] = _cli("session", "tell", str(tmp / "c.json"), "1", "--model", str(model))
    return out


def screening(planner: Planner, path: Path, repeats: int) -> dict:
    """The 10k-face mesh ranked in-process screened (``planner.screen_faces``) and exact (null) — the fastest
    of ``repeats`` each — and how far the screen agrees with the mesh: the top-10 sets' overlap, and of the
    candidates the screen keeps, the share the mesh keeps (and of the mesh's, the share the screen keeps)."""
    exact = Planner.load(planner.source, ["planner.screen_faces=null"])
    screened_s, r = _time(lambda: planner.rank(path, "pour", top=10), repeats)
    exact_s, e = _time(lambda: exact.rank(path, "pour", top=10), repeats)
    kept, truth = _screen_keep(planner, path), e.perception.keep
    return {
        "screen_faces": int(r.perception.screen_faces),
        "rank_screened_s": screened_s,
        "rank_exact_s": exact_s,
        "screen_top10_overlap": int(np.isin(r.index, e.index).sum()),
        "screen_keep_precision": float(truth[kept].mean()),
        "screen_keep_recall": float(kept[truth].mean()),
    }


def _screen_keep(planner: Planner, path: Path) -> np.ndarray:
    """The keep mask of the screen alone (before any candidate is verified on the mesh)."""
    per, _ = planner.perceive(path)
    return per.keep.copy()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="data/model/model.pt")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        planner = Planner.load(_model(a.model, tmp))
        rec = procedural_record("mug", 0)
        import trimesh

        mesh = trimesh.Trimesh(rec.vertices, rec.faces)
        mesh.export(tmp / "mug.obj")
        mesh_s, r = _time(lambda: planner.rank(tmp / "mug.obj", "pour", top=10), a.repeats)
        mesh_steps = r.seconds
        depth = _depth_scene(mesh, tmp)
        depth_s, r2 = _time(lambda: planner.rank(depth, "pour", top=10), a.repeats)
        # a smooth mug of 10k faces (Loop subdivision rounds it: a midpoint one would add no shape, and
        # the screen would agree with it trivially), like the scans and CAD files a lab has
        big = decimate(mesh.subdivide_loop(iterations=2), 10_000)
        big.export(tmp / "mug10k.obj")
        screen = screening(planner, tmp / "mug10k.obj", a.repeats)
        service = cold_and_warm(planner.source, tmp / "mug10k.obj", tmp, a.repeats)
        service["faces"] = int(len(big.faces))
    out = {
        "candidates": int(len(r.perception.candidates)),
        "mesh_s": mesh_s,
        "depth_s": depth_s,
        "mesh_steps": mesh_steps,
        "depth_steps": r2.seconds,
        "threads": torch.get_num_threads(),
        "goal_mesh_s": 1.0,
        "goal_depth_s": 2.0,
        **service,
        **screen,
        "goal_cold_help_s": 0.5,
        "goal_warm_score_s": 1.5,
        "goal_warm_ask_tell_s": 1.0,
    }
    out["summary"] = (
        f"planner: {out['candidates']:,} candidates ranked from a mesh in {mesh_s:.2f} s (goal 1 s), "
        f"from a 640×480 depth image in {depth_s:.2f} s (goal 2 s); cold --help {service['cold_help_s']:.2f} s "
        f"(goal 0.5), warm score of {service['faces']:,} faces {service['warm_score_s']:.2f} s (goal 1.5), warm "
        f"ask/tell ≤ {max(service['warm_ask_s'], service['warm_tell_s']):.2f} s (goal 1); in-process "
        f"{screen['rank_screened_s']:.2f} s screened on {screen['screen_faces']:,} faces vs "
        f"{screen['rank_exact_s']:.2f} s exact, top-10 overlap {screen['screen_top10_overlap']}/10"
    )
    print(
        f"cold (a fresh bakgrasp process) vs warm (bakgrasp serve), {service['faces']:,}-face mesh: "
        f"--help {service['cold_help_s']:.2f} s; "
        f"score {service['cold_score_s']:.2f} vs {service['warm_score_s']:.2f} s; "
        f"ask {service['cold_ask_s']:.2f} vs {service['warm_ask_s']:.2f} s; "
        f"tell {service['cold_tell_s']:.2f} vs {service['warm_tell_s']:.2f} s"
    )
    print(f"mesh : {mesh_s:.3f} s  ({', '.join(f'{k} {v:.3f}' for k, v in mesh_steps.items())})")
    print(f"depth: {depth_s:.3f} s  ({', '.join(f'{k} {v:.3f}' for k, v in r2.seconds.items())})")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
