"""The EOD stand-ins: real-sized, graspable like the paper's objects, resting the right way up."""

import numpy as np
import pytest

from bakgrasp import catalog
from bakgrasp.catalog import EOD
from bakgrasp.config import defaults
from bakgrasp.emulate.eod import instance
from bakgrasp.objects.ingest import procedural_record


def thinnest_suitable(obj, task: str) -> float:
    """The smallest principal-axis thickness over the parts of ``obj`` suitable for ``task`` (m)."""
    thin = []
    for part in catalog.get(obj.category).suitable_parts(task):
        pid = obj.part_names.index(part)
        v = obj.vertices[np.unique(obj.faces[obj.face_part == pid])]
        if len(v) > 3:
            w = np.linalg.eigh(np.cov((v - v.mean(0)).T))[1]
            thin.append(float(np.ptp(v @ w, axis=0).min()))
    return min(thin, default=np.inf)


@pytest.mark.parametrize("name", list(EOD))
def test_every_task_has_a_suitable_part_the_gripper_can_span(name):
    """Each pair's task leaves a part thinner than the gripper's opening, and the object is real-sized."""
    inst = instance(name, seed=0)
    ext = inst.vertices.max(0) - inst.vertices.min(0)
    lo, hi = catalog.get(inst.category).size_range
    assert lo / 2 <= ext.max() <= hi * 1.5, f"{name}: largest extent {ext.max():.3f} m"
    for task in EOD[name].tasks:
        assert thinnest_suitable(inst, task) < defaults().gripper.opening, f"{name}/{task}"


def test_the_span_check_rejects_a_category_scaled_stubby_screwdriver():
    """The training set's category scaling blows a stubby screwdriver up to a 70 mm handle: ungraspable
    for screwing (shaft and tip are off limits), which the EOD check would catch."""
    rec = procedural_record("screwdriver", 10_004, seed=0)
    assert rec.variant == "stubby"
    assert thinnest_suitable(rec, "screw") > defaults().gripper.opening


@pytest.mark.parametrize("name", [n for n, o in EOD.items() if o.upright])
def test_upright_objects_stand_on_their_base(name):
    """Mugs and pans: the opening faces up — the lowest 5 mm of the object is wide (its base)."""
    inst = instance(name, seed=0)
    z = inst.vertices[:, 2]
    low = inst.vertices[z < z.min() + 0.005]
    assert np.ptp(low[:, 0]) > 0.05 and np.ptp(low[:, 1]) > 0.05


def test_instances_are_seeded():
    a, b, c = instance("mug", 0), instance("mug", 0), instance("mug", 1)
    assert np.array_equal(a.vertices, b.vertices)
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)
