"""ξ1–ξ3 on analytic cases, without a simulator."""

import numpy as np
import pytest

from bakgrasp.sim.metrics import com_distance_score, finger_posture_score, grasp_matrix, isotropy_index

# a 0.1 × 0.04 × 0.04 m box centred at the origin, grasped across y (pads on the ±y faces)
L = float(np.linalg.norm([0.05, 0.02, 0.02]))  # largest CoM-to-surface distance
NORMALS = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])  # inward


def _pads(x0: float, spread: float = 0.005) -> np.ndarray:
    """Several contacts per pad: a small square on each face, centred at x = x0."""
    offs = np.array([[dx, dz] for dx in (-spread, spread) for dz in (-spread, spread)])
    left = np.stack([x0 + offs[:, 0], np.full(4, 0.02), offs[:, 1]], 1)
    right = np.stack([x0 + offs[:, 0], np.full(4, -0.02), offs[:, 1]], 1)
    return np.concatenate([left, right])


def _normals(k: int) -> np.ndarray:
    return np.concatenate([np.tile(NORMALS[0], (k, 1)), np.tile(NORMALS[1], (k, 1))])


def test_box_grasped_across_its_centre_has_xi2_near_one_and_off_centre_lower():
    centred = com_distance_score(_pads(0.0), np.zeros(3), L)
    off = com_distance_score(_pads(0.04), np.zeros(3), L)
    assert centred == pytest.approx(1.0)
    assert off < centred and off == pytest.approx(1 - 0.04 / L)


def test_misses_score_zero():
    for f in (
        lambda ok: com_distance_score(_pads(0.0), np.zeros(3), L, ok=ok),
        lambda ok: isotropy_index(_pads(0.0), _normals(4), np.zeros(3), L, ok=ok),
        lambda ok: finger_posture_score(np.array([0.01, 0.01]), 0.0, 0.02, ok=ok),
    ):
        assert float(f(False)) == 0.0 and float(f(True)) > 0.0


def test_isotropy_positive_for_antipodal_soft_fingers_and_higher_symmetric_than_skewed():
    two_points = np.array([[0.0, 0.02, 0.0], [0.0, -0.02, 0.0]])
    xi_sym = isotropy_index(two_points, NORMALS, np.zeros(3), L)
    assert xi_sym > 0.0  # the torsion column makes two contacts full rank
    skew_points = np.array([[0.04, 0.02, 0.0], [-0.04, -0.02, 0.0]])
    xi_skew = isotropy_index(skew_points, NORMALS, np.zeros(3), L)
    assert xi_skew < xi_sym
    # several contacts per pad: still positive, and centred beats off-centre
    assert isotropy_index(_pads(0.0), _normals(4), np.zeros(3), L) > isotropy_index(
        _pads(0.04), _normals(4), np.zeros(3), L
    )


def test_isotropy_is_invariant_to_object_scale_and_bounded():
    p = np.array([[0.01, 0.02, 0.0], [0.0, -0.02, 0.003]])
    a = isotropy_index(p, NORMALS, np.zeros(3), L)
    b = isotropy_index(10 * p, NORMALS, np.zeros(3), 10 * L)
    assert a == pytest.approx(b)
    assert 0.0 < a <= 1.0


def test_grasp_matrix_shape_and_batching():
    G = grasp_matrix(np.stack([_pads(0.0), _pads(0.01)]), np.stack([_normals(4)] * 2), np.zeros(3), L)
    assert G.shape == (2, 6, 32)
    xi = isotropy_index(np.stack([_pads(0.0), _pads(0.01)]), np.stack([_normals(4)] * 2), np.zeros(3), L)
    assert xi.shape == (2,) and xi[0] > xi[1]


def test_finger_posture_is_one_at_mid_range_and_zero_at_a_limit():
    assert finger_posture_score(np.array([0.0125, 0.0125]), 0.0, 0.025) == pytest.approx(1.0)
    assert finger_posture_score(np.array([0.0, 0.0]), 0.0, 0.025) == pytest.approx(0.0)
    assert finger_posture_score(np.array([0.025, 0.025]), 0.0, 0.025) == pytest.approx(0.0)
    assert finger_posture_score(np.array([0.0125, 0.025]), 0.0, 0.025) == pytest.approx(0.5)
