"""Gripper model, grasp grid and the kinematic (ray-batch) closing on shapes with known answers."""

import numpy as np
import pytest
import trimesh

from bakgrasp.config import defaults
from bakgrasp.grasp import gripper_rotation
from bakgrasp.sim.gripper import urdf
from bakgrasp.sim.kinematic import COLLISION, GRASP, NO_CONTACT, close_kinematic
from bakgrasp.sim.world import SimWorld

SPEC = defaults().gripper


@pytest.fixture(scope="module")
def world():
    w = SimWorld()
    yield w
    w.close()


def test_urdf_loads_with_two_limited_prismatic_fingers(world):
    gid = world.gripper(urdf(SPEC))
    p = world.p
    assert p.getNumJoints(gid, physicsClientId=world.cid) == 2
    for j in range(2):
        info = p.getJointInfo(gid, j, physicsClientId=world.cid)
        assert info[2] == p.JOINT_PRISMATIC
        assert info[8] == pytest.approx(0.0) and info[9] == pytest.approx(SPEC.stroke)
        assert info[10] == pytest.approx(SPEC.max_force)


def test_spec_validation():
    with pytest.raises(ValueError, match="stroke"):
        SPEC.replace(opening=0.04, stroke=0.03)
    with pytest.raises(ValueError, match="colour"):
        type(SPEC).model_validate({**SPEC.model_dump(), "colour": "red"})


def _closing_axis_along(axis: np.ndarray, normal: np.ndarray) -> float:
    """The roll ψ that puts the gripper's closing axis on ``axis`` (⊥ normal)."""
    for psi in np.linspace(0, np.pi, 721):
        y = gripper_rotation(normal[None], np.array([psi]))[0, :, 1]
        if abs(abs(float(y @ axis)) - 1) < 1e-6:
            return float(psi)
    raise AssertionError("no roll found")


def _bar(world):
    """A 200 × 30 × 30 mm bar in the world; grasps from the top face: (top normal, roll across, roll along)."""
    bar = trimesh.creation.box(extents=(0.2, 0.03, 0.03))
    world.load_object(bar.vertices, bar.faces)
    n = np.array([0.0, 0.0, 1.0])
    return bar, n, _closing_axis_along(np.array([0.0, 1.0, 0.0]), n), _closing_axis_along(np.array([1.0, 0.0, 0.0]), n)


def test_bar_grasped_across_its_width(world):
    _, n, across, along = _bar(world)
    g = np.array([[0, 0, 0.015, *n, across, 0.0], [0, 0, 0.015, *n, along, 0.0], [0, 0, 0.015, *n, across, 0.02]])
    r = close_kinematic(world, SPEC, g, radius=0.11)
    assert list(r.outcome) == [GRASP, NO_CONTACT, GRASP]
    np.testing.assert_allclose(r.q[0], [0.01, 0.01], atol=1e-6)  # (50 mm − 30 mm) / 2 per finger
    assert r.palm_offset[0] == pytest.approx(0.0, abs=1e-6)  # the palm came down onto the top face
    assert r.palm_offset[2] == pytest.approx(0.02, abs=1e-6)
    pts = r.contact_points[0][r.contact_mask[0]]
    np.testing.assert_allclose(np.abs(pts[:, 1]), 0.015, atol=1e-6)  # contacts on the ±y faces
    nrm = r.contact_normals[0][r.contact_mask[0]]
    np.testing.assert_allclose(np.abs(nrm[:, 1]), 1.0, atol=1e-6)
    assert (np.sign(nrm[:, 1]) == np.sign(pts[:, 1])).all()  # outward
    # standoff 2 cm: only the fingertip half of the pads (z < 0.015 + ...) still reaches the bar
    assert r.contact_mask[2].sum() < r.contact_mask[0].sum()


def test_point_at_the_bottom_of_a_narrow_slot_is_a_collision(world):
    block = trimesh.creation.box(extents=(0.1, 0.1, 0.08))
    slot = trimesh.creation.box(extents=(0.12, 0.01, 0.06))
    slot.apply_translation((0, 0, 0.04 - 0.03 + 1e-4))
    u = block.difference(slot, engine="manifold")
    world.load_object(u.vertices, u.faces)
    n = np.array([0.0, 0.0, 1.0])
    g = np.array([[0.0, 0.0, 0.04 - 0.06 + 1e-4, *n, 0.0, 0.0]])  # slot floor, 60 mm deep
    r = close_kinematic(world, SPEC, g, radius=0.1)
    assert r.outcome[0] == COLLISION and (r.q[0] == 0).all()


def test_physics_reference_closes_on_the_bar_like_the_fast_path(world):
    from bakgrasp.sim.physics import close_physics

    _, n, across, along = _bar(world)
    g = np.array([[0, 0, 0.015, *n, across, 0.0], [0, 0, 0.015, *n, along, 0.0]])
    ph = close_physics(world, SPEC, g, radius=0.11)
    kin = close_kinematic(world, SPEC, g, radius=0.11)
    assert list(ph.outcome) == list(kin.outcome) == [GRASP, NO_CONTACT]
    np.testing.assert_allclose(ph.q[0], kin.q[0], atol=1.5e-3)  # motors stall at the faces (±penetration)
    pts = ph.contact_points[0][ph.contact_mask[0]]
    np.testing.assert_allclose(np.abs(pts[:, 1]), 0.015, atol=2e-3)


def test_a_thin_post_between_any_ray_columns_blocks_the_approach(world):
    """A 3 mm post standing 60 mm above the target beside the centre line: the palm's exact sweep meets it."""
    bar, n, across, _ = _bar(world)
    post = trimesh.creation.box(extents=(0.003, 0.003, 0.06))
    post.apply_translation((0.0, 0.0075 + 0.02, 0.015 + 0.03))
    obj = trimesh.util.concatenate([bar, post])
    world.load_object(obj.vertices, obj.faces)
    g = np.array([[0, 0, 0.015, *n, across, 0.0]])
    c = close_kinematic(world, SPEC, g, radius=0.12)
    assert c.outcome[0] == COLLISION


def test_fingers_close_on_thin_posts_between_the_pad_rays(world):
    """Two 2 mm posts at x = ±4 mm (between the pad's ray columns at −8, 0, 8 mm): the exact pad sweep touches
    their faces at y = ±1 mm, q = 25 − 1 = 24 mm; the physics reference agrees."""
    from bakgrasp.sim.physics import close_physics

    bar, n, across, _ = _bar(world)
    parts = [bar]
    for x in (-0.004, 0.004):
        post = trimesh.creation.box(extents=(0.002, 0.002, 0.04))  # the palm stops on them 40 mm up,
        post.apply_translation((x, 0.0, 0.015 + 0.02))  # so the fingertips end level with the bar
        parts.append(post)
    obj = trimesh.util.concatenate(parts)
    world.load_object(obj.vertices, obj.faces)
    psi = _closing_axis_along(np.array([0.0, 1.0, 0.0]), n)  # closing along world y, pad width along x
    g = np.array([[0.0, 0.0, 0.015, *n, psi, 0.0]])
    r = close_kinematic(world, SPEC, g, radius=0.11)
    assert r.outcome[0] == GRASP
    assert r.palm_offset[0] == pytest.approx(0.04, abs=1e-9)
    np.testing.assert_allclose(r.q[0], [0.024, 0.024], atol=1e-9)
    first = r.contact_points[0, :, 0]
    np.testing.assert_allclose(np.abs(first[:, 1]), 0.001, atol=1e-9)
    assert (np.abs(np.abs(first[:, 0]) - 0.004) <= 0.001 + 1e-9).all()
    ph = close_physics(world, SPEC, g, radius=0.11)
    assert ph.outcome[0] == GRASP
    np.testing.assert_allclose(ph.q[0], r.q[0], atol=1.5e-3)


def test_faces_the_fingertips_rest_on_are_not_pad_contacts(world):
    """Grasped along the bar's length the fingertips end level with the top face: no contact."""
    bar, n, across, along = _bar(world)
    g = np.array([[0, 0, 0.015, *n, along, 0.0], [0, 0, 0.015, *n, across, 0.04]])
    r = close_kinematic(world, SPEC, g, radius=0.11)
    assert list(r.outcome) == [NO_CONTACT, NO_CONTACT]  # at d = 4 cm the fingertips are level with the top
    assert (r.q == SPEC.stroke).all()


def _brute_force(world, g: np.ndarray, spec, eps=2e-4, touch_tol=1e-3) -> tuple[np.ndarray, ...]:
    """(s_c [N], q [N, 2], touched [N, 2]) by :func:`prism_max` over every triangle for every grasp: no
    shortcut, no pruning (touched: a triangle facing the pad within touch_tol of the finger's stop)."""
    from bakgrasp.grasp import Grasps
    from bakgrasp.sim.sweep import prism_max

    G = Grasps.from_array(g)
    o2, L, fx = spec.opening / 2, spec.finger_length, spec.finger_width / 2
    links = [
        ((-spec.palm_height / 2, -spec.palm_width / 2), (spec.palm_height / 2, spec.palm_width / 2), 0.0),
        ((-fx, o2), (fx, o2 + spec.finger_thickness), L),
        ((-fx, -o2 - spec.finger_thickness), (fx, -o2), L),
    ]
    s_c, q = np.zeros(len(g)), np.full((len(g), 2), spec.stroke)
    touched = np.zeros((len(g), 2), dtype=bool)
    for j, (R, p, d) in enumerate(zip(G.rotations(), G.point, G.standoff)):
        lt = (world.triangles - p) @ R  # [T, 3, 3] gripper-frame corners
        for lo, hi, tip in links:
            ab = np.concatenate([lt[..., :2], tip - lt[..., 2:]], axis=-1)
            s_c[j] = max(s_c[j], prism_max(ab, np.array(lo), np.array(hi))[0].max())
        s_f = s_c[j] + d
        for f, sign in ((0, 1.0), (1, -1.0)):
            ab = np.stack([lt[..., 0], lt[..., 2], sign * lt[..., 1]], axis=-1)
            h = prism_max(ab, np.array([-fx, -s_f + eps]), np.array([fx, -s_f + L - eps]))[0]
            h = np.where(h <= o2 + touch_tol, h, -np.inf)
            stop = h.max()
            if stop >= o2 - spec.stroke:
                q[j, f] = np.clip(o2 - stop, 0.0, spec.stroke)
                touched[j, f] = ((sign * world.face_normals @ R[:, 1] > 0.5) & (h >= stop - touch_tol)).any()
    return s_c, q, touched


def test_the_pruned_sweep_equals_brute_force_on_a_fine_mesh(world):
    """The approach and the fingers' stops skip triangles that cannot decide them: on a fine mesh (small
    triangles, most crossing a footprint's side) every grasp's palm offset and finger positions equal the
    brute-force maximum over all triangles."""
    from bakgrasp.grasp import grid

    mesh = trimesh.creation.capsule(height=0.08, radius=0.025, count=[24, 24]).subdivide()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 1, 0]))
    world.load_object(mesh.vertices, mesh.faces)
    pts, fid = trimesh.sample.sample_surface(mesh, 40, seed=3)
    space = defaults().grasp.robot()
    g = grid(space.replace(points=40), pts, mesh.face_normals[fid]).array()
    g = np.concatenate([g, [[0.3, 0.3, 0.3, 1.0, 0.0, 0.0, 0.0, 0.0]]])  # far from the object: nothing met
    r = close_kinematic(world, SPEC, g, radius=0.1)
    s_c, q, touched = _brute_force(world, g, SPEC)
    np.testing.assert_allclose(r.palm_offset - g[:, 7], s_c, rtol=0, atol=1e-12)
    free = r.outcome != COLLISION
    np.testing.assert_allclose(r.q[free], q[free], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.contact_mask[free, :, 0], touched[free])
    assert free.sum() > 40 and (r.outcome == GRASP).sum() > 20 and r.outcome[-1] == NO_CONTACT


def test_reloading_a_geometry_reuses_its_shape_and_answers_for_it(world):
    """The world keeps the last collision shape: a, b, a again — each load's rays hit that object."""
    a, b = trimesh.creation.icosphere(2, 0.05), trimesh.creation.box((0.2, 0.2, 0.2))
    down = np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]])
    for mesh, top in ((a, 0.05), (b, 0.1), (a, 0.05), (a, 0.05)):
        world.load_object(mesh.vertices, mesh.faces)
        assert world.ray_batch(*down, 2.0)[0][0] == pytest.approx(1.0 - top, abs=2e-3)
        assert len(world.triangles) == len(mesh.faces)
        world.clear_object()
