"""The exact prism sweep against dense brute force, and its edge–edge case."""

import numpy as np

from bakgrasp.sim.sweep import prism_max


def _brute(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int = 160) -> float:
    """Largest h over a dense barycentric grid of the triangle, restricted to the footprint."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    a, b = i[keep] / n, j[keep] / n
    pts = tri[0] + a[:, None] * (tri[1] - tri[0]) + b[:, None] * (tri[2] - tri[0])
    inside = ((pts[:, :2] >= lo) & (pts[:, :2] <= hi)).all(axis=1)
    return float(pts[inside, 2].max()) if inside.any() else -np.inf


def test_prism_max_is_an_upper_bound_within_the_grid_error_of_brute_force():
    rng = np.random.default_rng(0)
    tri = rng.uniform(-1, 1, size=(300, 3, 3))
    lo = rng.uniform(-0.6, 0.0, size=(300, 2))
    hi = lo + rng.uniform(0.05, 0.8, size=(300, 2))
    h, arg = prism_max(tri, lo, hi)
    met = 0
    for k in range(len(tri)):
        b = _brute(tri[k], lo[k], hi[k])
        if np.isfinite(b):
            met += 1
            assert h[k] >= b - 1e-12  # exact max ≥ any sampled point
            assert h[k] <= b + 0.03  # and the grid's spacing away at most
            assert (arg[k, :2] >= lo[k] - 1e-9).all() and (arg[k, :2] <= hi[k] + 1e-9).all()
            assert arg[k, 2] == h[k]
        elif np.isfinite(h[k]):  # a sliver the grid missed: the point must still be in the triangle ∩ box
            assert (arg[k, :2] >= lo[k] - 1e-9).all() and (arg[k, :2] <= hi[k] + 1e-9).all()
    assert met > 100
    mn, mx = tri[..., :2].min(axis=1), tri[..., :2].max(axis=1)
    apart = ((mx < lo) | (mn > hi)).any(axis=1)  # bounding boxes apart: the kinematic path's prefilter
    assert np.isneginf(h[apart]).all()


def test_edge_crossing_the_footprint_without_any_vertex_or_corner_inside():
    """A long thin triangle passes through the footprint's middle: only its edge crossings count."""
    tri = np.array([[[-1.0, -0.01, 0.0], [1.0, -0.01, 2.0], [1.0, 0.01, 2.0]]])
    h, arg = prism_max(tri, np.array([-0.1, -0.1]), np.array([0.1, 0.1]))
    np.testing.assert_allclose(h[0], 1.1, atol=1e-12)  # h = 1 + a on the long edges, largest at a = 0.1
    np.testing.assert_allclose(arg[0, 0], 0.1)


def test_footprint_corner_inside_a_large_tilted_triangle():
    tri = np.array([[[-5.0, -5.0, 0.0], [5.0, -5.0, 10.0], [0.0, 5.0, 5.0]]])  # h = a + 5 on its plane
    h, arg = prism_max(tri, np.array([0.0, 0.0]), np.array([1.0, 1.0]))
    np.testing.assert_allclose(h[0], 6.0)
    np.testing.assert_allclose(arg[0, 0], 1.0, atol=1e-12)  # attained along a = 1 (any b)
