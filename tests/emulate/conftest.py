"""One emulated cell with the red hammer on the table, shared by the module's tests (PyBullet, ~3 s)."""

import numpy as np
import pytest

from bakgrasp.catalog import EOD
from bakgrasp.config import defaults
from bakgrasp.emulate.cell import Cell
from bakgrasp.emulate.eod import Physics, instance, sample_physics


@pytest.fixture(scope="session")
def hammer_cell(tmp_path_factory):
    spec = defaults().gripper
    cell = Cell(spec, defaults().emulate.cell, tmp_path_factory.mktemp("emulate-meshes"), defaults().grasp.max_standoff)
    obj = EOD["red_hammer"]
    rec = instance("red_hammer", seed=0)

    def load(friction=None):
        rng = np.random.default_rng(0)
        ph = sample_physics(
            obj, rec.vertices, rec.faces, rec.face_part, rec.part_names, rng, (0.4, 0.8), 1.0, (0.3, 0.6)
        )
        if friction is not None:
            ph = Physics(ph.mass, friction, ph.com)
        return cell.load_object(
            "red_hammer", obj.category, rec.vertices, rec.faces, rec.face_part, rec.part_names, ph, rng
        )

    yield cell, rec, load
    cell.close()


def part_top_grasp(true_obj, rec, part: str, psi: float, d: float) -> np.ndarray:
    """A top-down world grasp at the centre of ``part``'s bounding box, on that part's top."""
    wv = true_obj.world_vertices()
    pid = rec.part_names.index(part)
    pv = wv[np.unique(rec.faces[rec.face_part == pid])]
    c = (pv.min(axis=0) + pv.max(axis=0)) / 2
    return np.array([c[0], c[1], pv[:, 2].max(), 0.0, 0.0, 1.0, psi, d])
