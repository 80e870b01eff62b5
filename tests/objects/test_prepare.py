import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from bakgrasp import catalog
from bakgrasp.objects.generators import generate
from bakgrasp.objects.prepare import MeshError, prepare, principal_frame


def _rotated_box(extents=(0.3, 0.1, 0.04), seed=0):
    box = trimesh.creation.box(extents=extents)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = (1.0, -2.0, 0.5)
    box.apply_transform(T)
    return box


def test_alignment_puts_the_long_axis_on_x_and_the_com_at_the_origin():
    box = _rotated_box()
    p = prepare(box, None, "knife", np.random.default_rng(0))
    ext = p.mesh.extents
    assert ext[0] > ext[1] > ext[2]
    np.testing.assert_allclose(p.mesh.center_mass, 0.0, atol=1e-9)
    lo, hi = catalog.get("knife").size_range
    assert lo <= ext[0] <= hi + 1e-9
    np.testing.assert_allclose(ext[1] / ext[0], 0.1 / 0.3, rtol=1e-6)  # uniform scale
    assert np.isclose(np.linalg.det(principal_frame(box)[:3, :3]), 1.0)


@pytest.mark.parametrize("category,seed", [("hammer", 2), ("hammer", 0), ("mug", 1), ("scissors", 0)])
def test_frame_does_not_depend_on_the_pose_of_the_input(category, seed):
    from scipy.spatial import cKDTree

    g = generate(category, np.random.default_rng(seed))
    a = prepare(g.mesh, g.face_part, category, np.random.default_rng(0))
    moved = g.mesh.copy()
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=4).as_matrix()
    T[:3, 3] = (0.3, 0.1, -0.2)
    moved.apply_transform(T)
    b = prepare(moved, g.face_part, category, np.random.default_rng(0))
    # the same surface (as a point set: a symmetric object may map onto itself with vertices permuted)
    d, _ = cKDTree(a.mesh.vertices).query(b.mesh.vertices)
    assert d.max() < 1e-6


def test_small_hole_is_filled_and_labels_follow():
    box = trimesh.creation.box(extents=(0.2, 0.1, 0.05))
    labels = np.arange(12, dtype=np.int16) % 2
    keep = np.ones(12, bool)
    keep[3] = False
    holed = trimesh.Trimesh(box.vertices, box.faces[keep], process=False)
    p = prepare(holed, labels[keep], "knife", np.random.default_rng(0))
    assert p.mesh.is_watertight and len(p.mesh.faces) == 12
    assert len(p.face_part) == 12 and set(p.face_part.tolist()) <= {0, 1}
    assert any("filled holes" in r for r in p.repairs)


def test_inward_normals_are_flipped():
    box = trimesh.creation.box(extents=(0.2, 0.1, 0.05))
    inside_out = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    p = prepare(inside_out, None, "knife", np.random.default_rng(0))
    assert p.mesh.volume > 0 and any("flipped" in r for r in p.repairs)


def test_source_scale_keeps_metres_and_refuses_millimetres_with_a_hint():
    box = trimesh.creation.box(extents=(0.25, 0.03, 0.02))
    p = prepare(box, None, "knife", np.random.default_rng(0), scale="source", units="m")
    assert np.isclose(p.mesh.extents.max(), 0.25)
    mm = box.copy()
    mm.apply_scale(1000.0)
    with pytest.raises(MeshError, match=r"absurd size.*units in mm\? set objects.units=mm"):
        prepare(mm, None, "knife", np.random.default_rng(0), scale="source", units="m")
    p = prepare(mm, None, "knife", np.random.default_rng(0), scale="source", units="mm")
    assert np.isclose(p.mesh.extents.max(), 0.25)


def test_mass_properties_scale_consistently():
    g = generate("mug", np.random.default_rng(0))
    p = prepare(g.mesh, g.face_part, "mug", np.random.default_rng(1))
    assert p.mesh.volume > 0
    I = p.mesh.moment_inertia
    np.testing.assert_allclose(I, I.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(I) > 0)
    w = np.diag(I)
    assert w[0] <= w[1] + 1e-12 and w[1] <= w[2] + 1e-12  # smallest moment on x
