"""The ingest stage end to end on tiny configs: procedural, resumable, and every kind of bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bakgrasp import catalog
from bakgrasp.errors import StageFailed
from bakgrasp.io import read_json
from bakgrasp.objects.generators import generate
from bakgrasp.objects.store import ObjectRecord, load_objects
from bakgrasp.pipeline.ingest import run_ingest


def test_procedural_ingest_writes_objects_manifest_report_and_gallery(compose, tmp_path):
    cfg = compose("objects.per_category=1", "objects.categories=[mug,hammer,knife]")
    rep = run_ingest(cfg)
    assert rep["objects"] == 3 and rep["categories"] == {"mug": 1, "knife": 1, "hammer": 1}
    assert rep["skipped"] == []
    on_disk = read_json(tmp_path / "reports" / "ingest.json")
    assert on_disk["objects"] == 3
    assert (tmp_path / "reports" / "ingest" / "gallery.png").stat().st_size > 10_000
    recs = load_objects(tmp_path / "data" / "objects")
    assert [r.object_id for r in recs] == ["mug_0000", "hammer_0000", "knife_0000"]  # config order
    for r in recs:
        assert r.voxels.shape == (50, 50, 50) and r.voxels.any()
        assert r.labelled and (r.face_part >= 0).all()
        assert r.mesh.is_watertight
        np.testing.assert_allclose(r.center_mass, 0, atol=1e-9)
        lo, hi = catalog.get(r.category).size_range
        assert lo - 1e-9 <= r.extents.max() <= hi + 1e-9
        # the voxel map puts every vertex inside the grid
        u = r.vertices @ r.voxel_transform[:3, :3].T + r.voxel_transform[:3, 3]
        assert u.min() >= 0.99 and u.max() <= 49.01


def test_same_seed_same_bytes_and_resume_reuses_files(compose, tmp_path):
    cfg = compose("objects.per_category=1", "objects.categories=[pan,spoon]")
    run_ingest(cfg)
    f = tmp_path / "data" / "objects" / "pan_0000.npz"
    first = f.read_bytes()
    mtime = f.stat().st_mtime_ns
    rep = run_ingest(cfg)
    assert rep["reused"] == 2 and f.stat().st_mtime_ns == mtime
    f.unlink()
    rep = run_ingest(cfg)
    assert rep["reused"] == 1 and f.read_bytes() == first
    # fewer objects asked for: the stale file goes
    run_ingest(compose("objects.per_category=1", "objects.categories=[spoon]"))
    assert not f.exists()


def test_more_objects_keep_the_existing_ones(compose):
    a = run_ingest(compose("objects.per_category=1", "objects.categories=[fork]"))
    b = compose("objects.per_category=2", "objects.categories=[fork]")
    rep = run_ingest(b)
    assert a["objects"] == 1 and rep["objects"] == 2 and rep["reused"] == 1


def test_total_caps_the_sum_round_robin(compose):
    from bakgrasp.objects.sources import category_counts

    counts = category_counts(list(catalog.CATEGORY_NAMES), 47, 605)
    assert sum(counts.values()) == 605 and set(counts.values()) == {46, 47}


# ----------------------------------------------------------------------------- importers, bad input


def _write(path: Path, data: bytes | str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _mesh_file(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(str(path))
    return path


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """A ModelNet40-style folder with good meshes and one of each kind of broken input."""
    root = tmp_path / "meshes"
    g = generate("mug", np.random.default_rng(0))
    _mesh_file(root / "cup" / "train" / "good_mug.obj", g.mesh)  # via category_map cup -> mug
    names = catalog.get("mug").parts
    _write(root / "cup" / "train" / "good_mug.parts.txt", "\n".join(names[i] for i in g.face_part) + "\n")
    h = generate("hammer", np.random.default_rng(1))
    _mesh_file(root / "hammer" / "plain_hammer.ply", h.mesh)  # no labels: kept, masked
    ok = _mesh_file(root / "hammer" / "truncated.ply", h.mesh).read_bytes()
    _write(root / "hammer" / "truncated.ply", ok[: len(ok) // 2])
    _write(root / "hammer" / "notes.xyz", "0 0 0\n1 1 1\n")
    _write(root / "hammer" / "empty.obj", b"")
    _write(root / "hammer" / "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    # closed but flat: two triangles back to back
    _write(root / "hammer" / "flat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n")
    box = trimesh.creation.box(extents=(0.3, 0.05, 0.03))
    tube = trimesh.creation.cylinder(radius=0.02, height=0.2, sections=24)
    side = np.abs(tube.face_normals[:, 2]) < 0.5  # both caps missing: 24-edge holes, nothing small to fill
    _mesh_file(root / "hammer" / "open_tube.stl", trimesh.Trimesh(tube.vertices, tube.faces[side], process=False))
    keep = np.ones(12, bool)
    keep[5] = False  # one triangle missing: repairable
    _mesh_file(root / "hammer" / "holed_box.stl", trimesh.Trimesh(box.vertices, box.faces[keep], process=False))
    _mesh_file(root / "pen" / "dense_pen.off", trimesh.creation.icosphere(subdivisions=5))  # 20k faces
    _mesh_file(root / "chair" / "chair.obj", box)
    return root


def _reasons(rep: dict) -> dict[str, str]:
    return {Path(s["path"]).name: s["reason"] for s in rep["skipped"]}


def test_bad_inputs_are_skipped_with_reasons_and_good_ones_kept(compose, dataset, tmp_path):
    cfg = compose(
        "objects=files", f"objects.root={dataset}", "objects.max_faces=10000", "objects.max_failed_fraction=1.0"
    )
    rep = run_ingest(cfg)
    why = _reasons(rep)
    assert "unreadable" in why["truncated.ply"]
    assert "unsupported extension '.xyz'" in why["notes.xyz"]
    assert "empty file" in why["empty.obj"]
    assert "non-finite" in why["nan.obj"]
    assert "zero volume" in why["flat.obj"]
    assert "objects.max_faces=10,000" in why["dense_pen.off"]
    assert "unknown category folder 'chair'" in why["chair"]
    for s in rep["skipped"]:
        assert s["path"].startswith(str(dataset)), "the reason names the file"
    assert rep["objects"] == 4 and rep["categories"] == {"mug": 1, "hammer": 3}
    recs = {r.object_id: r for r in load_objects(tmp_path / "data" / "objects")}
    mug = recs["mug_train_good_mug"]
    assert mug.labelled and (mug.face_part >= 0).all()
    plain = recs["hammer_plain_hammer"]
    assert not plain.labelled and (plain.face_part == -1).all()
    holed = recs["hammer_holed_box"]
    assert any("filled holes" in r for r in holed.repairs)
    tube = recs["hammer_open_tube"]  # both caps missing: MeshFix closes it
    assert tube.mesh.is_watertight and any("MeshFix" in r for r in tube.repairs)
    assert any(e["object_id"] == "hammer_holed_box" for e in rep["repaired"])


def test_source_units_catch_millimetre_files(compose, tmp_path):
    root = tmp_path / "mm"
    box = trimesh.creation.box(extents=(250.0, 30.0, 20.0))  # a knife in millimetres
    _mesh_file(root / "knife" / "mm_knife.stl", box)
    cfg = compose("objects=files", f"objects.root={root}", "objects.scale=source")
    with pytest.raises(StageFailed):
        run_ingest(cfg)
    rep = read_json(tmp_path / "reports" / "ingest.json")
    assert "set objects.units=mm" in rep["skipped"][0]["reason"]
    rep = run_ingest(compose("objects=files", f"objects.root={root}", "objects.scale=source", "objects.units=mm"))
    assert rep["objects"] == 1


def test_bad_label_file_keeps_the_object_unlabelled(compose, tmp_path):
    root = tmp_path / "lab"
    g = generate("knife", np.random.default_rng(0))
    _mesh_file(root / "knife" / "k.obj", g.mesh)
    _write(root / "knife" / "k.parts.txt", "blade\nhandle\n")  # far too few lines
    rep = run_ingest(compose("objects=files", f"objects.root={root}"))
    rec = load_objects(tmp_path / "data" / "objects")[0]
    assert not rec.labelled
    assert "2 labels for" in " ".join(rep["repaired"][0]["repairs"])


def test_shapenet_layout(compose, tmp_path):
    root = tmp_path / "ShapeNetCore.v2"
    g = generate("mug", np.random.default_rng(4))
    _mesh_file(root / "03797390" / "abc123" / "models" / "model_normalized.obj", g.mesh)
    _mesh_file(root / "03797390" / "v1model" / "model.obj", g.mesh)
    (root / "03797390" / "broken_model").mkdir(parents=True)
    _mesh_file(root / "04379243" / "table1" / "models" / "model_normalized.obj", trimesh.creation.box())
    rep = run_ingest(compose("objects=shapenet", f"objects.root={root}"))
    assert rep["categories"] == {"mug": 2}
    why = _reasons(rep)
    assert "not in objects.synsets" in why["04379243"]
    assert "no models/model_normalized.obj" in why["broken_model"]


def test_folder_without_any_usable_mesh_exits_non_zero_with_a_message(root, tmp_path, tiny_overrides, clean_env):
    bad = tmp_path / "bad"
    _write(bad / "mug" / "a.obj", b"")
    _write(bad / "mug" / "b.obj", "garbage garbage\n\x00\x01")
    r = subprocess.run(
        [sys.executable, "stages/ingest.py", "objects=files", f"objects.root={bad}", *tiny_overrides],
        cwd=root,
        env=clean_env,
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0
    assert r.returncode == 2 and "0 usable meshes among 2 inputs" in r.stderr and "a.obj" in r.stderr
    assert read_json(tmp_path / "reports" / "ingest.json")["objects"] == 0


def test_config_errors_name_the_key(compose, tmp_path):
    with pytest.raises(ValueError, match="objects.root is not set"):
        run_ingest(compose("objects=files"))
    with pytest.raises(ValueError, match=r"objects.categories\[0\]='chairs': 'chairs' is not a catalog category"):
        run_ingest(compose("objects.categories=[chairs]"))
    with pytest.raises(ValueError, match="is not a folder"):
        run_ingest(compose("objects=files", f"objects.root={tmp_path / 'nope'}"))


def test_object_file_contract_loads_without_pickle(compose, tmp_path):
    run_ingest(compose("objects.per_category=1", "objects.categories=[can]"))
    path = tmp_path / "data" / "objects" / "can_0000.npz"
    with np.load(path, allow_pickle=False) as z:
        assert z["voxels"].dtype == np.uint8 and z["faces"].dtype == np.int32
        assert str(z["category"]) == "can"
    bad = tmp_path / "bad.npz"
    bad.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="bad.npz"):
        ObjectRecord.load(bad)
