"""The true object's contact shapes stay on its mesh (emulate.decompose)."""

import numpy as np
import pybullet as pb
import pytest
import trimesh

from bakgrasp.config import defaults
from bakgrasp.emulate.decompose import decompose, excess, read_hulls
from bakgrasp.emulate.eod import instance

THRESHOLD = defaults().emulate.cell.coacd_threshold


@pytest.fixture(scope="module")
def hammer(tmp_path_factory):
    rec = instance("red_hammer", seed=0)
    d = tmp_path_factory.mktemp("decompose")
    exact = d / "hammer.obj"
    trimesh.Trimesh(rec.vertices, rec.faces, process=False).export(exact)
    cid = pb.connect(pb.DIRECT)
    yield pb, cid, exact, trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    pb.disconnect(cid)


def test_coacd_pieces_hug_the_mesh_where_vhacd_hulls_stand_proud(hammer):
    """CoACD's pieces lie within 1 mm of the hammer's surface over 90 % of their area; V-HACD's hulls at
    the old 50,000 voxels stand out by more than 1 mm over a large part of theirs (a voxel is ~2 mm)."""
    p, cid, exact, mesh = hammer
    co, vh = exact.with_name("co.obj"), exact.with_name("vh.obj")
    decompose(p, cid, exact, co, "coacd", THRESHOLD, 50000)
    decompose(p, cid, exact, vh, "vhacd", THRESHOLD, 50000)
    good, old = excess(mesh, read_hulls(co)), excess(mesh, read_hulls(vh))
    assert good["outside_p90_m"] <= 1e-3 and good["volume_ratio"] < 1.1, good
    assert old["outside_over_1mm"] > 0.3 and old["volume_ratio"] > 1.2, old
    for piece in read_hulls(co):  # every piece is a convex hull Bullet can collide as it is
        assert piece.is_watertight and np.isclose(piece.volume, piece.convex_hull.volume, rtol=1e-3)


def test_coacd_is_the_same_every_time(hammer):
    p, cid, exact, _ = hammer
    a, b = exact.with_name("a.obj"), exact.with_name("b.obj")
    decompose(p, cid, exact, a, "coacd", THRESHOLD, 50000)
    decompose(p, cid, exact, b, "coacd", THRESHOLD, 50000)
    assert a.read_bytes() == b.read_bytes()


def test_a_failed_decomposition_names_the_mesh(hammer, tmp_path):
    p, cid, _, _ = hammer
    bad = tmp_path / "not-a-mesh.obj"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(RuntimeError, match="not-a-mesh.obj"):
        decompose(p, cid, bad, tmp_path / "out.obj", "coacd", THRESHOLD, 50000)
    assert not (tmp_path / "out.obj").exists()
