import numpy as np
import trimesh

from bakgrasp.objects.voxels import apply, voxel_transform, voxelize


def test_box_fills_exactly_the_cells_it_meets():
    box = trimesh.creation.box(extents=(2.05, 1.05, 0.45))
    T = np.eye(4)
    T[:3, :3] *= 10.0
    T[:3, 3] = 25.0  # u = 10 x + 25: faces at u = 14.75/35.25, 19.75/30.25, 22.75/27.25 (mid-cell)
    grid, T2 = voxelize(box.vertices, box.faces, 50, transform=T)
    assert T2 is T
    expect = np.zeros_like(grid)
    expect[14:36, 19:31, 22:28] = True
    assert grid.sum() == expect.sum() == 22 * 12 * 6
    np.testing.assert_array_equal(grid, expect)


def test_default_transform_centres_and_fits_the_longest_axis():
    bounds = np.array([[-0.1, -0.02, 0.0], [0.2, 0.02, 0.05]])
    T = voxel_transform(bounds, 50, padding=1)
    lo, hi = apply(T, bounds)
    assert np.isclose(lo[0], 1.0) and np.isclose(hi[0], 49.0)
    np.testing.assert_allclose((lo + hi) / 2, 25.0)
    assert np.isclose(T[0, 0], T[1, 1]) and np.isclose(T[1, 1], T[2, 2])  # isotropic


def test_sphere_volume_and_thin_plate_visible():
    s = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    grid, T = voxelize(s.vertices, s.faces, 50, padding=1)
    cell = 1.0 / T[0, 0]
    vol = grid.sum() * cell**3
    assert 4.19 < vol < 4.19 * 1.25  # the surface shell adds about one cell's thickness
    assert grid[25, 25, 25] and not grid[0, 0, 0] and not grid[1, 1, 1]
    plate = trimesh.creation.box(extents=(0.3, 0.05, 0.002))  # a 2 mm blade, cells are 6 mm
    g, _ = voxelize(plate.vertices, plate.faces, 50)
    assert g.any(axis=2).sum() >= 48 * 7  # every (x, y) column the plate covers has an occupied cell


def test_hollow_cup_stays_open():
    outer = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=48)
    inner = trimesh.creation.cylinder(radius=0.8, height=2.0, sections=48)
    inner.apply_translation((0, 0, 0.3))
    cup = outer.difference(inner, engine="manifold")
    grid, T = voxelize(cup.vertices, cup.faces, 50)
    centre = apply(T, np.array([[0.0, 0.0, 0.5]]))[0].astype(int)
    assert not grid[tuple(centre)], "the inside of an open cup is empty"
    wall = apply(T, np.array([[0.9, 0.0, 0.0]]))[0].astype(int)
    assert grid[tuple(wall)]
