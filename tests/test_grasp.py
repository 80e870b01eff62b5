"""The grasp's one home: the grid, poses in any frame, the one encoder, BO's unit box; nobody else knows the
column layout."""

import re
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bakgrasp.config import defaults
from bakgrasp.grasp import Grasps, SearchBox, encode, grid, gripper_rotation, sample_surface

ROOT = Path(__file__).resolve().parents[1]
SPACE = defaults().grasp


def _random_grasps(n: int, seed: int) -> Grasps:
    rng = np.random.default_rng(seed)
    nrm = rng.normal(size=(n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return Grasps(rng.normal(size=(n, 3)) * 0.05, nrm, rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 0.04, n))


def test_grid_is_the_papers_4500_point_major():
    box = trimesh.creation.box(extents=(0.1, 0.05, 0.04))
    pts, nrm, _ = sample_surface(box, SPACE.points, seed=1)
    g = grid(SPACE, pts, nrm)
    assert len(g) == SPACE.grasps_per_object == 4500 and g.array().shape == (4500, 8)
    np.testing.assert_allclose(g.point[:9], np.repeat(pts[:1], 9, 0))
    assert list(g.roll[:9]) == [0, 0, 0, np.pi / 4, np.pi / 4, np.pi / 4, np.pi / 2, np.pi / 2, np.pi / 2]
    assert list(g.standoff[:3]) == [0.0, 0.02, 0.04]
    assert list(grid(SPACE.robot(), pts, nrm).standoff[:3]) == [0.0, 0.015, 0.03]
    assert SPACE.max_standoff == 0.04 and SPACE.standoff_range == (0.0, 0.03) and SPACE.roll_range == (0, np.pi / 2)
    a, b = sample_surface(box, 500, seed=1), sample_surface(box, 500, seed=1)
    np.testing.assert_array_equal(a[0], b[0])


def test_array_layout_round_trips_and_batches_slice():
    g = _random_grasps(7, 0)
    h = Grasps.from_array(g.array())
    for f in ("point", "normal", "roll", "standoff"):
        np.testing.assert_array_equal(getattr(g, f), getattr(h, f))
    assert len(g[2]) == 1 and len(g[[0, 3]]) == 2 and len(Grasps.concat([g, g[1:3]])) == 9
    np.testing.assert_array_equal(g.replace(standoff=0.01).standoff, np.full(7, 0.01))
    with pytest.raises(ValueError, match=r"\[N, 8\]"):
        Grasps.from_array(np.zeros((3, 7)))
    with pytest.raises(TypeError, match="no field"):
        g.replace(width=1.0)


def test_pose_has_approach_against_the_normal_and_the_palm_along_it():
    g = _random_grasps(50, 1)
    T = g.poses()
    R = T[:, :3, :3]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), (50, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)
    np.testing.assert_allclose(R[:, :, 2], -g.normal, atol=1e-12)
    np.testing.assert_allclose(T[:, :3, 3], g.point + g.standoff[:, None] * g.normal, atol=1e-12)
    np.testing.assert_allclose(g.poses(np.full(50, 0.07))[:, :3, 3], g.point + 0.07 * g.normal, atol=1e-12)
    back = Grasps.from_poses(g.poses(np.full(50, 0.07)), g.standoff, palm_offset=0.07)  # and back from poses
    np.testing.assert_allclose(back.poses(), T, atol=1e-12)
    np.testing.assert_allclose(back.point, g.point, atol=1e-12)
    np.testing.assert_allclose(np.mod(back.roll - g.roll + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
    R0, R90 = gripper_rotation(g.normal[:1], np.array([0.0])), gripper_rotation(g.normal[:1], np.array([np.pi / 2]))
    assert abs(float(R0[0, :, 1] @ R90[0, :, 1])) < 1e-12  # roll by 90° turns the closing axis


def test_a_frame_change_moves_the_poses_with_it():
    """Grasps expressed in another frame (rotation, translation, scale mm → m) are the same gripper poses."""
    g = _random_grasps(40, 2)
    F = np.eye(4)
    F[:3, :3] = 1000.0 * Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    F[:3, 3] = [12.0, -3.0, 40.0]
    h = g.transformed(F)
    Tg, Th = g.poses(), h.poses()
    np.testing.assert_allclose(Th[:, :3, :3], F[:3, :3] @ Tg[:, :3, :3] / 1000.0, atol=1e-9)
    np.testing.assert_allclose(Th[:, :3, 3], Tg[:, :3, 3] @ F[:3, :3].T + F[:3, 3], atol=1e-9)
    np.testing.assert_allclose(h.standoff, 1000.0 * g.standoff)
    back = h.transformed(np.linalg.inv(F))
    np.testing.assert_allclose(back.poses(), Tg, atol=1e-9)
    with pytest.raises(ValueError, match="rotation"):
        g.transformed(np.diag([1.0, 2.0, 1.0, 1.0]))


def test_one_encoder_for_numpy_and_torch():
    g = _random_grasps(30, 3)
    T = np.eye(4)
    T[:3, :3] *= 400.0
    T[:3, 3] = 25.0
    f_np = encode(g, T, 50, SPACE.d_scale)
    f_t = encode(torch.from_numpy(g.array()), torch.from_numpy(T), 50, SPACE.d_scale)
    np.testing.assert_allclose(f_np, f_t.numpy(), atol=1e-6)
    assert f_np.dtype == np.float32 and f_t.dtype == torch.float64
    np.testing.assert_allclose(f_np[:, 7], g.standoff * SPACE.d_scale, rtol=1e-6)
    assert (f_np[:, 6] >= 0).all() and (f_np[:, 6] < 1).all()  # ψ/π mod 1: a parallel gripper's symmetry
    x = torch.from_numpy(g.array()).requires_grad_(True)
    encode(x, T, 50, SPACE.d_scale).sum().backward()
    assert torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0


def test_search_box_maps_grasps_to_the_unit_cube_and_back():
    g = _random_grasps(20, 4).replace(roll=np.linspace(0, np.pi / 2, 20), standoff=np.linspace(0, 0.03, 20))
    box = SearchBox.of(g.point.min(0) - 1e-6, g.point.max(0) + 1e-6, SPACE)
    u = np.concatenate([box.surface_unit(g), box.continuous_unit(g)], axis=1)
    assert u.shape == (20, 8) and u.min() >= 0 and u.max() <= 1
    back = box.with_continuous(g, u)
    np.testing.assert_allclose(back.roll, g.roll, atol=1e-12)
    np.testing.assert_allclose(back.standoff, g.standoff, atol=1e-12)
    b = box.bounds()
    np.testing.assert_allclose(b[0] + u * (b[1] - b[0]), g.array(), atol=1e-9)  # what φ(x)'s transform does
    assert box.set_standoff(u[0], 0.015)[7] == pytest.approx(0.5)


# names that hold grasps in the [N, 8] layout, and what indexing a column of them looks like
_GRASP_NAMES = r"(?:x|xw|g|grasp|grasps|grasps_world|x_local|cand|candidates|pts|side|run_grasp)"
_COLUMN = re.compile(_GRASP_NAMES + r"\[(?:[^\]]*,\s*)?(?:\.\.\.,\s*)?(?:0:3|3:6|6|7|6:7|7:8|:7|:3)\]")


def test_no_code_outside_the_grasp_module_indexes_grasp_columns():
    offenders = []
    for folder in ("src", "stages", "benchmarks", "scripts"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.name == "grasp.py" and path.parent.name == "bakgrasp":
                continue
            for k, line in enumerate(path.read_text().splitlines(), 1):
                if _COLUMN.search(line):
                    offenders.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not offenders, "grasp columns indexed by number outside bakgrasp.grasp:\n" + "\n".join(offenders)
    assert _COLUMN.search("n = x[:, 3:6]") and _COLUMN.search("d = grasp[7]") and _COLUMN.search("xw[..., 0:3]")
    assert not _COLUMN.search("tri[:, 0]") and not _COLUMN.search("x[idx]")
