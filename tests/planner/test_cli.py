"""The `bakgrasp` command as a user runs it: JSON out, one-line errors, and a session whose calls are separate
processes.  Most calls run in this process (click's CliRunner); the session test alternates with real ones."""

import json
from pathlib import Path

import numpy as np
import trimesh

from bakgrasp.planner import GraspSession, Planner

from .conftest import cli, cli_process


def test_score_json_on_a_mesh_in_millimetres(tiny_model, mallet_obj, tmp_path):
    m = trimesh.load(mallet_obj, force="mesh")
    m.apply_translation([0.1, 0.2, 0.3])
    m.apply_scale(1000.0)
    mm = tmp_path / "m.ply"
    m.export(mm)
    out = json.loads(
        cli("score", mm, "--task", "pound", "--top", "5", "--units", "mm", "--json", "--model", tiny_model).stdout
    )
    assert [g["rank"] for g in out["grasps"]] == [1, 2, 3, 4, 5]
    for g in out["grasps"]:
        T = np.asarray(g["pose"])
        assert T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1])
        assert all(0 <= g[k] <= 1 for k in ("xi1", "xi2", "xi3", "zeta"))
        assert set(g) >= {"point", "normal", "roll", "standoff"}
        assert (np.abs(np.asarray(g["point"]) - m.bounds.mean(0)) <= m.extents / 2 + 1.0).all()  # mm, on the mesh
    # the same grasps (by candidate) as on the file in metres at the origin, their poses moved and scaled
    base = {
        g["candidate"]: np.asarray(g["pose"])
        for g in json.loads(
            cli("score", mallet_obj, "--task", "pound", "--top", "5", "--json", "--model", tiny_model).stdout
        )["grasps"]
    }
    common = [g for g in out["grasps"] if g["candidate"] in base]
    assert len(common) >= 3  # float rounding of the moved vertices may swap near-ties
    for g in common:
        T0 = base[g["candidate"]].copy()
        T0[:3, 3] = (T0[:3, 3] + [0.1, 0.2, 0.3]) * 1000.0
        np.testing.assert_allclose(np.asarray(g["pose"]), T0, atol=0.05)
    human = cli("score", mallet_obj, "--task", "pound", "--top", "3", "--model", tiny_model).stdout
    assert "xi2" in human and len(human.strip().splitlines()) == 3 + 3  # title, header, rule, 3 rows


def test_ros_poses_are_the_json_poses_in_metres_with_a_pre_grasp(tiny_model, mallet_obj, tmp_path):
    """``--format ros`` on a mesh in mm: PoseStamped fields whose quaternion is the pose's rotation and whose
    position is the pose's in metres; the pre-grasp 0.05 m back along the approach axis z_g."""
    from scipy.spatial.transform import Rotation

    m = trimesh.load(mallet_obj, force="mesh")
    m.apply_scale(1000.0)
    mm = tmp_path / "m.ply"
    m.export(mm)
    args = ("score", mm, "--task", "pound", "--top", "3", "--units", "mm", "--model", tiny_model)
    poses = [np.asarray(g["pose"]) for g in json.loads(cli(*args, "--json").stdout)["grasps"]]
    ros = json.loads(cli(*args, "--format", "ros", "--frame-id", "mallet", "--approach", "0.05").stdout)
    assert ros["frame_id"] == "mallet" and len(ros["grasps"]) == 3
    for T, g in zip(poses, ros["grasps"]):
        for key, back in (("grasp", 0.0), ("pre_grasp", 0.05)):
            msg = g[key]
            assert msg["header"]["frame_id"] == "mallet"
            q = msg["pose"]["orientation"]
            R = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
            np.testing.assert_allclose(R, T[:3, :3], atol=1e-5)
            assert q["w"] >= 0
            p = np.array([msg["pose"]["position"][c] for c in "xyz"])
            np.testing.assert_allclose(p, T[:3, 3] / 1000.0 - back * T[:3, 2], atol=1e-6)


def test_score_draws_the_ranked_grippers(tiny_model, mallet_obj, tmp_path):
    png = tmp_path / "top.png"
    r = cli("score", mallet_obj, "--task", "pound", "--top", "4", "--picture", png, "--model", tiny_model)
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"picture: {png}" in r.stderr


def test_score_several_files_in_one_call_goes_on_past_a_bad_one(tiny_model, mallet_obj, tmp_path):
    """One model load for a batch: one JSON object per line, each naming its file; a missing file is one
    line on stderr, the others are scored, the exit status is 2."""
    other = tmp_path / "m2.obj"
    other.write_bytes(Path(mallet_obj).read_bytes())
    r = cli(
        "score",
        mallet_obj,
        tmp_path / "missing.obj",
        other,
        "--task",
        "pound",
        "--top",
        "2",
        "--json",
        "--model",
        tiny_model,
        check=False,
    )
    assert r.returncode == 2 and "missing.obj" in r.stderr
    lines = [json.loads(x) for x in r.stdout.strip().splitlines()]
    assert [x["observation"] for x in lines] == [str(mallet_obj), str(other)]
    assert lines[0]["grasps"] == lines[1]["grasps"]  # the same mesh, the same ranking


def test_plan_on_a_depth_image(tiny_model, depth_scene):
    out = json.loads(
        cli(
            "plan",
            "--depth",
            depth_scene["depth"],
            "--intrinsics",
            depth_scene["intrinsics"],
            "--camera-pose",
            depth_scene["pose"],
            "--task",
            "handover",
            "--top",
            "4",
            "--json",
            "--model",
            tiny_model,
        ).stdout
    )
    assert len(out["grasps"]) == 4


def test_a_session_across_processes_equals_one_in_process(tiny_model, mallet_obj, tmp_path):
    f = tmp_path / "s.json"
    cli(
        "session",
        "new",
        f,
        "--mesh",
        mallet_obj,
        "--task",
        "pound",
        "--method",
        "bak",
        "--seed",
        "4",
        "--trials",
        "6",
        "--model",
        tiny_model,
    )
    scores = [2, 0, 3, 1, 4, 2]
    asked = []
    for i, y in enumerate(scores):  # the state lives in the file: calls alternate with separate processes
        run = cli_process if i in (1, 4) else cli
        asked.append(json.loads(run("session", "ask", f, "--json", "--model", tiny_model).stdout))
        (cli_process if i in (2, 4) else cli)("session", "tell", f, y, "--model", tiny_model)
    shown = json.loads(
        cli("session", "show", f, "--json", "--picture", tmp_path / "s.png", "--model", tiny_model).stdout
    )
    assert [h["score"] for h in shown["history"]] == scores and (tmp_path / "s.png").stat().st_size > 10_000
    s = GraspSession.start(Planner.load(tiny_model), mallet_obj, "pound", method="bak", seed=4, trials=6)
    for a, y in zip(asked, scores):
        g = s.ask().record()
        assert g["kernel"] == a["kernel"] and g["candidate"] == a["candidate"]
        np.testing.assert_allclose(g["pose"], a["pose"], atol=1e-6)
        s.tell(y)


def test_session_reject_skips_or_counts_a_proposal_the_robot_cannot_plan(tiny_model, mallet_obj, tmp_path):
    """``session reject``: a first trial's candidate gives way to the next by the same score, a BO proposal
    to the nearest grasp not rejected; neither is a trial. ``--count-as 0`` tells it as a trial instead."""
    f = tmp_path / "r.json"
    m = ("--model", tiny_model)
    cli("session", "new", f, "--mesh", mallet_obj, "--task", "pound", "--method", "se", "--trials", "5", *m)
    ask = lambda: json.loads(cli("session", "ask", f, "--json", *m).stdout)
    first = ask()
    out = cli("session", "reject", f, "--reason", "IK failed", *m).stdout
    assert "not counted as a trial" in out
    second = ask()
    grasp = lambda g: (g["point"], g["normal"], g["roll"], g["standoff"])
    assert second["trial"] == 0 and second["kernel"] == "init" and grasp(second) != grasp(first)
    for y in (1, 2, 0):
        cli("session", "tell", f, y, *m)
        ask()
    bo = ask()  # trial 3: BO's first proposal
    assert bo["trial"] == 3 and bo["kernel"] != "init"
    cli("session", "reject", f, *m)
    moved = ask()
    assert moved["trial"] == 3 and grasp(moved) != grasp(bo)
    out = cli("session", "reject", f, "--count-as", "0", "--reason", "collision", *m).stdout
    assert "told as trial 4 with score 0" in out
    doc = json.loads(f.read_text())
    assert [r["reason"] for r in doc["rejected"]] == ["IK failed", ""] and doc["trials"][-1]["rejected"] == "collision"
    shown = json.loads(cli("session", "show", f, "--json", *m).stdout)
    assert [h["score"] for h in shown["history"]] == [1, 2, 0, 0] and shown["rejected"] == 2
    r = cli("session", "reject", f, *m, check=False)
    assert r.returncode == 2 and "reject without ask" in r.stderr


def test_bad_inputs_are_one_line_and_non_zero(tiny_model, mallet_obj, depth_scene, tmp_path):
    def fails(*args, match):
        r = cli(*args, check=False)
        assert r.returncode != 0 and match in r.stderr and "Traceback" not in r.stderr, r.stderr[-1500:]
        return r

    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    fails("score", txt, "--task", "pour", "--model", tiny_model, match="not a mesh")
    empty = tmp_path / "empty.ply"
    empty.write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    fails("score", empty, "--task", "pour", "--model", tiny_model, match="empty")
    fails(
        "session",
        "new",
        tmp_path / "d.json",
        "--depth",
        depth_scene["depth"],
        "--task",
        "pour",
        "--model",
        tiny_model,
        match="needs --intrinsics and --camera-pose",
    )
    fails("score", mallet_obj, "--task", "fly", "--model", tiny_model, match="'fly' is not one of")
    f = tmp_path / "s.json"
    cli("session", "new", f, "--mesh", mallet_obj, "--task", "pound", "--trials", "4", "--model", tiny_model)
    fails("session", "tell", f, "3", "--model", tiny_model, match="tell without ask")
    cli("session", "ask", f, "--model", tiny_model)
    before = f.read_bytes()
    fails("session", "tell", f, "5", "--model", tiny_model, match="score='5'")
    assert f.read_bytes() == before
    other = tmp_path / "other.pt"
    import torch

    from bakgrasp.config import defaults
    from bakgrasp.model import TOGCNN, save_model

    torch.manual_seed(1)
    save_model(other, TOGCNN(defaults().model), {"grasp": defaults(["grasp.points=60"]).grasp.to_dict()})
    fails("session", "ask", f, "--model", other, match="another model")
    fails("session", "new", f, "--mesh", mallet_obj, "--task", "pound", "--model", tiny_model, match="already there")
    assert f.read_bytes() == before


def test_every_option_of_every_command_has_help():
    import click

    from bakgrasp.cli import main

    def bare(cmd, path=()):
        if isinstance(cmd, click.Group):
            return [b for n, c in cmd.commands.items() for b in bare(c, (*path, n))]
        return [(" ".join(path), p.opts[0]) for p in cmd.params if isinstance(p, click.Option) and not p.help]

    assert bare(main) == []
