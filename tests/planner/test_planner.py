"""The planner on a mesh (any units and placement), a point cloud and a depth image; sessions ask/tell."""

import json

import numpy as np
import pytest

from bakgrasp.errors import InputError, NoAcceptedGrasp, StaleInput
from bakgrasp.planner import CloudObservation, DepthObservation, GraspSession, MeshObservation, Planner
from bakgrasp.planner.session import Proposal
from bakgrasp.planner.session_file import seal


@pytest.fixture(scope="module")
def planner(tiny_model):
    return Planner.load(tiny_model)


def _check_ranking(r, top):
    assert len(r) == top == len(r.records())
    assert r.xi.shape == (top, 3) and ((r.xi >= 0) & (r.xi <= 1)).all() and ((r.zeta >= 0) & (r.zeta <= 1)).all()
    R = r.poses[:, :3, :3]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(R[:, :, 2], -r.grasps.unit_normals(), atol=1e-9)  # approach against the normal
    assert (np.diff(r.zeta * r.xi[:, 1]) <= 1e-12).all()  # the planner's default order: ζ̂ · ξ̂2


def test_a_mesh_ranking_in_its_own_frame_and_units(planner, mallet_obj, tmp_path):
    """The same mallet moved and written in millimetres: the same grasps, their poses in the new frame."""
    import trimesh

    r = planner.rank(mallet_obj, "pound", top=8)
    _check_ranking(r, 8)
    m = trimesh.load(mallet_obj, force="mesh")
    shift = np.array([0.3, -0.2, 0.05])
    m.apply_translation(shift)
    m.apply_scale(1000.0)
    mm = tmp_path / "mallet_mm.stl"
    m.export(mm)
    r2 = planner.rank(MeshObservation(mm, "mm"), "pound", top=8)
    same = np.isin(r.index, r2.index)
    assert same.mean() >= 0.75  # float rounding of the moved vertices may swap near-ties
    for i in np.nonzero(same)[0]:
        j = int(np.nonzero(r2.index == r.index[i])[0][0])
        expect = r.poses[i].copy()
        expect[:3, 3] = (expect[:3, 3] + shift) * 1000.0
        np.testing.assert_allclose(r2.poses[j], expect, atol=0.05)  # mm
    # the reconstruction the network saw comes back in the input's frame
    np.testing.assert_allclose(r2.mesh().bounds, m.bounds, atol=0.5)


def test_wrong_units_and_unknown_tasks_are_refused(planner, mallet_obj):
    with pytest.raises(InputError, match="units"):
        planner.rank(MeshObservation(mallet_obj, 1000.0), "pound")  # a 230 m mallet
    with pytest.raises(InputError, match="task='fly'"):
        planner.rank(mallet_obj, "fly")


def test_depth_image_and_cloud_rankings_are_in_the_world_frame(planner, depth_scene, tmp_path):
    import open3d as o3d

    obs = DepthObservation(depth_scene["depth"], depth_scene["intrinsics"], depth_scene["pose"])
    r = planner.rank(obs, "pound", top=5)
    _check_ranking(r, 5)
    truth = depth_scene["mesh"]
    # the grasp points lie on the object (world frame), within the reconstruction's error
    assert (np.abs(r.grasps.point - truth.bounds.mean(0)) <= (truth.extents / 2 + 0.01)).all()
    assert (r.poses[:, 2, 3] > -0.002).all()  # nothing below the table
    # the same scene as a point cloud (the depth image back-projected, saved as PLY)
    pts, _ = obs.load()
    ply = tmp_path / "scene.ply"
    o3d.io.write_point_cloud(str(ply), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    rc = planner.rank(CloudObservation(ply), "pound", top=5)
    _check_ranking(rc, 5)
    assert (np.abs(rc.grasps.point - truth.bounds.mean(0)) <= (truth.extents / 2 + 0.01)).all()


def test_a_session_survives_restarts_and_refuses_bad_tells(planner, mallet_obj, tmp_path, tiny_model):
    path = tmp_path / "s.json"
    s = GraspSession.start(planner, mallet_obj, "pound", method="bak", seed=2, path=path, trials=6)
    once = GraspSession.start(planner, mallet_obj, "pound", method="bak", seed=2, path=None, trials=6)
    with pytest.raises(InputError, match="tell without ask"):
        s.tell(2)
    scores = [1, 3, 0.5, 2, 4, 1]
    for y in scores:
        g = GraspSession.load(path, planner).ask()
        assert isinstance(g, Proposal) and g.pose.shape == (4, 4)
        again = GraspSession.load(path, planner).ask()  # asking twice: the same grasp
        np.testing.assert_array_equal(g.pose, again.pose)
        before = path.read_bytes()
        for bad in (5, -1, "x", float("nan")):
            with pytest.raises(InputError, match="score"):
                GraspSession.load(path, planner).tell(bad)
        assert path.read_bytes() == before  # a refused tell leaves the file as it was
        GraspSession.load(path, planner).tell(y)
        h = once.ask()
        np.testing.assert_allclose(h.pose, g.pose, atol=1e-12)
        once.tell(y)
    done = GraspSession.load(path, planner)
    assert [t["score"] for t in done.trials] == scores and done.done
    assert [t["kernel"] for t in done.trials][:3] == ["init"] * 3
    with pytest.raises(InputError, match="all 6 trials"):
        done.ask()
    other = tmp_path / "other.pt"
    other.write_bytes(tiny_model.read_bytes() + b"\0")  # a different file is a different model
    blob = json.loads(path.read_text())
    blob["model"]["digest"] = "0" * 16
    blob["digest"] = seal(blob)  # a sealed file made with another model (an unsealed edit is refused as such)
    path.write_text(json.dumps(blob))
    with pytest.raises(StaleInput, match="another model"):
        GraspSession.load(path, planner)


def test_a_robot_check_moves_rejected_proposals(tiny_model, mallet_obj):
    """With a feasibility check that rejects every grasp with its point at x > 0 (half the mallet), and
    enough repair checks and pool candidates (200: an untrained model's pool of 20 can hold too few on the
    accepted half) to reach an accepted grasp, no trial lands there."""
    planner = Planner.load(tiny_model, ["planner.session.repair_checks=5000", "planner.min_candidates=200"])
    accept = lambda c: bool(c.grasp.point[0, 0] <= 0.0)  # c: a Candidate (grasp and pose, input frame)
    s = GraspSession.start(planner, mallet_obj, "pound", method="se", seed=0, trials=6, accept=accept)
    for _ in range(6):
        g = s.ask()
        assert g.grasp.point[0, 0] <= 0.0
        s.tell(1.0)


def test_a_proposal_the_robot_rejects_is_never_returned(tiny_model, mallet_obj, tmp_path):
    """A check that rejects every grasp: the first ask raises NoAcceptedGrasp and leaves the file as it was
    (a second ask raises the same); under ``unaccepted=keep`` the proposal comes flagged accepted=False."""
    planner = Planner.load(tiny_model, ["planner.session.repair_checks=3"])
    path = tmp_path / "s.json"
    s = GraspSession.start(
        planner, mallet_obj, "pound", method="se", seed=0, trials=4, path=path, accept=lambda c: False
    )
    before = path.read_bytes()
    for _ in range(2):
        with pytest.raises(NoAcceptedGrasp, match="trial 0, member 0: the robot's check rejected"):
            s.ask()
        assert path.read_bytes() == before and s.state["pending"] is None
    keep = Planner.load(tiny_model, ["planner.session.repair_checks=3", "planner.session.unaccepted=keep"])
    k = GraspSession.start(keep, mallet_obj, "pound", method="se", seed=0, trials=4, accept=lambda c: False)
    g = k.ask()
    assert g.accepted is False and g.record()["accepted"] is False
    k.tell(0.0)
    assert k.trials[0]["accepted"] is False


def test_search_finds_an_accepted_grasp_past_the_budget(tiny_model, mallet_obj, tmp_path):
    """``unaccepted=search`` with a budget of one check: every proposal is still on the accepted half (x ≤ 0);
    and a session loaded with a check its start did not have skips a rejected first-trial candidate."""
    planner = Planner.load(
        tiny_model,
        ["planner.session.repair_checks=1", "planner.session.unaccepted=search", "planner.min_candidates=200"],
    )
    accept = lambda c: bool(c.grasp.point[0, 0] <= 0.0)
    s = GraspSession.start(planner, mallet_obj, "pound", method="se", seed=0, trials=5, accept=accept)
    for _ in range(5):
        g = s.ask()
        assert g.grasp.point[0, 0] <= 0.0 and g.accepted is True
        s.tell(1.0)
    path = tmp_path / "late.json"
    plain = GraspSession.start(planner, mallet_obj, "pound", method="se", seed=0, trials=5, path=path)
    first = plain.ask()
    assert plain.state["pending"][0]["accepted"] is None  # no check: no verdict
    later = GraspSession.load(path, planner, accept=lambda c: not np.allclose(c.grasp.point, first.grasp.point))
    later.state["pending"] = None  # ask again, now with the robot's check
    g = later.ask()
    assert g.accepted is True and not np.allclose(g.grasp.point, first.grasp.point) and g.kernel == "init"


def test_a_model_logged_to_mlflow_loads_from_its_run_uri(tiny_model, tmp_path, monkeypatch):
    """``Planner.load("runs:/<id>/model.pt")``: the artifact the train stage logs, fetched through MLflow."""
    import mlflow

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    before = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(uri)
    try:
        exp = mlflow.create_experiment("planner-test", artifact_location=(tmp_path / "artifacts").as_uri())
        with mlflow.start_run(experiment_id=exp) as run:
            mlflow.log_artifact(str(tiny_model))
        p = Planner.load(f"runs:/{run.info.run_id}/model.pt")
        assert p.digest == Planner.load(tiny_model).digest
        with pytest.raises(InputError, match="cannot fetch the model from MLflow"):
            Planner.load(f"runs:/{'0' * 32}/model.pt")
    finally:
        mlflow.set_tracking_uri(before)


def test_a_bad_intrinsics_file_names_the_key(tmp_path):
    from bakgrasp.planner.observation import read_intrinsics

    k = tmp_path / "K.json"
    k.write_text(json.dumps({"width": 640, "height": 480, "fx": 500, "fy": 500, "cx": 320}))
    with pytest.raises(InputError, match=r"K\.json: cy: Field required"):
        read_intrinsics(k)
    k.write_text(json.dumps({"width": 640, "height": 480, "fx": "wide", "fy": 500, "cx": 320, "cy": 240}))
    with pytest.raises(InputError, match=r"K\.json: fx: "):
        read_intrinsics(k)
    k.write_text("{not json")
    with pytest.raises(InputError, match=r"K\.json: not JSON"):
        read_intrinsics(k)
    assert read_intrinsics(_write(k, cy=240)).cy == 240


def _write(path, **extra):
    path.write_text(json.dumps({"width": 640, "height": 480, "fx": 500, "fy": 500, "cx": 320, **extra}))
    return path


def test_a_fine_mesh_is_screened_and_what_is_given_is_exact(tiny_model, mallet_obj, tmp_path):
    """A mesh with more than ``planner.screen_faces`` faces: its candidates (sampled on the mesh itself)
    are approached on a decimated copy; the ranked grasps and a session's pool are approached again on the
    mesh, and equal, bit for bit, what the unscreened planner finds for them."""
    import trimesh

    fine = tmp_path / "fine.obj"
    trimesh.load(mallet_obj, force="mesh").subdivide().subdivide().export(fine)
    screened = Planner.load(tiny_model, ["planner.screen_faces=300"])
    exact = Planner.load(tiny_model, ["planner.screen_faces=null"])
    r, e = screened.rank(fine, "pound", top=8), exact.rank(fine, "pound", top=8)
    per, ref = r.perception, e.perception
    assert 0 < per.screen_faces <= 300 and ref.screen_faces == 0 and ref.exact is None
    np.testing.assert_array_equal(per.candidates, ref.candidates)
    assert per.exact[r.index].all() and not per.exact.all()
    for name in ("palm_offset", "outcome", "keep", "clear"):
        np.testing.assert_array_equal(getattr(per, name)[r.index], getattr(ref, name)[r.index])
    assert ref.keep[r.index].all()
    common = [(i, int(np.nonzero(e.index == k)[0][0])) for i, k in enumerate(r.index) if k in e.index]
    assert len(common) >= 6  # the screen keeps nearly what the mesh keeps (here: all 8)
    for i, j in common:
        np.testing.assert_array_equal(r.poses[i], e.poses[j])
    s = GraspSession.start(screened, fine, "pound", path=tmp_path / "s.json")
    np.testing.assert_array_equal(s.palm, ref.palm_offset[s.pool_index])
    assert ref.clear[s.pool_index].all()
