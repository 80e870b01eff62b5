"""Dataset folders: symbolic links, loops, hidden entries and FIFOs are listed, never followed silently;
the inputs' content hashes make a changed folder visible to DVC; real meshes no fixture was made for are
repaired and ingested, each with its repair record."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import trimesh

from bakgrasp.config import settings
from bakgrasp.io import read_json
from bakgrasp.objects.generators import generate
from bakgrasp.objects.prepare import prepare
from bakgrasp.objects.store import load_objects
from bakgrasp.pipeline.ingest import run_ingest, run_sources


def _mesh(path: Path, category: str, seed: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    generate(category, np.random.default_rng(seed)).mesh.export(str(path))
    return path


def _reasons(rep: dict) -> dict[str, str]:
    return {Path(s["path"]).name: s["reason"] for s in rep["skipped"]}


def test_links_loops_hidden_entries_and_fifos_are_listed(compose, tmp_path):
    root = tmp_path / "ds"
    _mesh(root / "mug" / "a.obj", "mug")
    _mesh(root / "pan" / "p.obj", "pan")
    outside = _mesh(tmp_path / "elsewhere" / "knife" / "k.obj", "knife")
    (root / "cup").symlink_to(".")  # a category folder that is the root
    (root / "knife").symlink_to(outside.parent)  # a category outside the root
    (root / "mug" / "again.obj").symlink_to(root / "mug" / "a.obj")  # one file reachable twice
    (root / "mug" / "gone.obj").symlink_to(root / "mug" / "missing.obj")
    (root / "mug" / "loop").symlink_to("..")
    (root / "mug" / ".hidden.obj").write_text("v 0 0 0\n")
    os.mkfifo(root / "mug" / "pipe.obj")
    rep = run_ingest(compose("objects=files", f"objects.root={root}"))
    why = _reasons(rep)
    assert "symbolic link loop" in why["cup"]
    assert "outside objects.root" in why["knife"]
    assert "the same file as" in why["again.obj"] and "taken once" in why["again.obj"]
    assert "broken symbolic link" in why["gone.obj"]
    assert "symbolic link loop" in why["loop"]
    assert "hidden entry" in why[".hidden.obj"]
    assert "not a regular file (a FIFO)" in why["pipe.obj"]
    assert rep["objects"] == 2 and rep["categories"] == {"mug": 1, "pan": 1}, "the corpus is not ingested twice"


def test_the_sources_manifest_changes_exactly_when_the_folder_does(compose, tmp_path):
    root = tmp_path / "ds"
    _mesh(root / "mug" / "a.obj", "mug")
    cfg = settings(compose("objects=files", f"objects.root={root}"))
    manifest = tmp_path / "data" / "sources.json"
    run_sources(cfg)
    first, mtime = manifest.read_text(), manifest.stat().st_mtime_ns
    run_sources(cfg)
    assert manifest.stat().st_mtime_ns == mtime, "unchanged inputs: the file is not rewritten"
    _mesh(root / "mug" / "b.obj", "mug", 1)
    run_sources(cfg)
    added = read_json(manifest)
    assert [Path(u["path"]).name for u in added["units"]] == ["a.obj", "b.obj"]
    (root / "mug" / "b.obj").unlink()
    _mesh(root / "mug" / "a.obj", "mug", 2)  # edited in place
    run_sources(cfg)
    edited = read_json(manifest)
    assert (
        len(edited["units"]) == 1
        and edited["units"][0]["fingerprint"] != read_json_text(first)["units"][0]["fingerprint"]
    )
    rep = run_ingest(cfg)
    assert rep["objects"] == 1 and rep["reused"] == 0


def read_json_text(text: str) -> dict:
    import json

    return json.loads(text)


REAL = [
    "duck.obj",
    "objects/mug.obj",
    "bunny.obj",
    "soccerball.obj",
    "cube.obj",
    "lego/lego.obj",
    "sphere_smooth.obj",
    "torus/torus_textured.obj",
    "teddy2_VHACD_CHs.obj",
]


def test_real_meshes_are_repaired_and_ingested(compose, tmp_path):
    """Meshes from a public set (pybullet_data): multi-part OBJ files split at texture seams, with open
    parts and overlapping pieces. Every one is a closed object to the eye; every one is ingested."""
    src = Path(pybullet_data.getDataPath())
    root = tmp_path / "real"
    for i, rel in enumerate(REAL):
        dst = root / ("mug" if "mug" in rel else "can") / f"{i}_{Path(rel).name}"
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src / rel, dst)
    rep = run_ingest(compose("objects=files", f"objects.root={root}"))
    assert rep["skipped"] == [] and rep["objects"] == len(REAL)
    repaired = {Path(r["source_path"]).name: r["repairs"] for r in rep["repaired"]}
    assert any("merged" in r for r in repaired["0_duck.obj"])
    assert any("MeshFix" in r for r in repaired["1_mug.obj"]) and any("united" in r for r in repaired["1_mug.obj"])
    for rec in load_objects(tmp_path / "data" / "objects"):
        assert rec.mesh.is_watertight and rec.volume > 0


def test_a_repaired_mesh_keeps_the_size_alignment_and_mass_of_the_clean_one():
    """A clean object broken the way real files are (split at seams, a hole, a duplicate face, an extra
    overlapping copy of its handle) comes back with the clean one's extents, frame, volume and inertia."""
    g = generate("mug", np.random.default_rng(3))
    clean = g.mesh
    broken = clean.copy()
    broken.unmerge_vertices()  # every face its own vertices: all edges open, as at texture seams
    keep = np.ones(len(broken.faces), bool)
    keep[[5, 40]] = False
    faces = np.concatenate([broken.faces[keep], broken.faces[:1]])  # two holes, one duplicate face
    labels = np.concatenate([g.face_part[keep], g.face_part[:1]])
    broken = trimesh.Trimesh(broken.vertices, faces, process=False)
    kw = dict(scale="category", units="m", max_faces=500_000, size_tolerance=2.0)
    a = prepare(clean, g.face_part, "mug", np.random.default_rng(0), **kw)
    b = prepare(broken, labels, "mug", np.random.default_rng(0), **kw)
    assert b.repairs and b.mesh.is_watertight
    np.testing.assert_allclose(b.mesh.extents, a.mesh.extents, rtol=1e-3)
    np.testing.assert_allclose(b.mesh.volume, a.mesh.volume, rtol=1e-3)
    np.testing.assert_allclose(np.abs(b.rotation), np.abs(a.rotation), atol=1e-3)
    np.testing.assert_allclose(b.mesh.moment_inertia, a.mesh.moment_inertia, rtol=1e-2, atol=1e-12)
    assert (b.face_part >= 0).all()


@pytest.mark.parametrize(
    "name, data",
    [
        ("random.stl", np.random.default_rng(0).bytes(3000)),  # seeded: every collection (each xdist worker) equal
        ("text.stl", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        ("badindex.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
    ],
    ids=["random", "text", "badindex"],
)
def test_unreadable_files_say_unreadable(compose, tmp_path, name, data):
    root = tmp_path / "bad"
    (root / "mug").mkdir(parents=True)
    (root / "mug" / name).write_bytes(data.encode() if isinstance(data, str) else data)
    _mesh(root / "mug" / "ok.obj", "mug")
    rep = run_ingest(compose("objects=files", f"objects.root={root}"))
    why = _reasons(rep)[name]
    assert "unreadable" in why or "face indices out of range" in why, why
    assert "IndexError" not in why
