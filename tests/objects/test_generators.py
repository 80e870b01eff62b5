import numpy as np
import pytest

from bakgrasp import catalog
from bakgrasp.catalog import VARIANTS
from bakgrasp.objects.generators import GENERATORS, generate

ALL = [(c, v) for c in catalog.CATEGORY_NAMES for v in VARIANTS[c]]


def test_every_category_has_a_generator_with_several_variants():
    assert set(GENERATORS) == set(catalog.CATEGORY_NAMES)
    for c in catalog.CATEGORY_NAMES:
        assert len(VARIANTS[c]) >= 3, c


@pytest.mark.parametrize("category,variant", ALL)
def test_variant_is_one_watertight_solid_with_every_face_labelled(category, variant):
    for seed in (0, 1):
        g = generate(category, np.random.default_rng(seed), variant)
        m = g.mesh
        assert m.is_watertight and m.is_winding_consistent
        assert m.volume > 0
        assert len(m.split(only_watertight=False)) == 1, "parts must touch: one connected solid"
        assert g.face_part.shape == (len(m.faces),)
        cat = catalog.get(category)
        present = set(np.unique(g.face_part).tolist())
        assert present == set(range(len(cat.parts))), f"every part of {category} appears"


def test_same_seed_same_object_other_seed_other_object():
    a = generate("hammer", np.random.default_rng(7))
    b = generate("hammer", np.random.default_rng(7))
    c = generate("hammer", np.random.default_rng(8))
    assert a.variant == b.variant
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.face_part, b.face_part)
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.allclose(a.mesh.vertices, c.mesh.vertices)


def test_parts_sit_where_they_should():
    """Geometry sanity: the mug handle sticks out of the body, the bottle cap is on top."""
    g = generate("mug", np.random.default_rng(3), "round")
    cat = catalog.get("mug")
    ctr = g.mesh.triangles_center
    handle = ctr[g.face_part == cat.part_id("handle")]
    body = ctr[g.face_part == cat.part_id("body")]
    assert handle[:, 0].max() > body[:, 0].max() + 0.01
    g = generate("bottle", np.random.default_rng(3), "wine")
    cat = catalog.get("bottle")
    ctr = g.mesh.triangles_center
    assert ctr[g.face_part == cat.part_id("cap"), 2].min() > ctr[g.face_part == cat.part_id("body"), 2].mean()


def test_unknown_names_fail_clearly():
    with pytest.raises(KeyError, match="chair"):
        generate("chair", np.random.default_rng(0))
    with pytest.raises(KeyError, match="variants"):
        generate("mug", np.random.default_rng(0), "teapot")
