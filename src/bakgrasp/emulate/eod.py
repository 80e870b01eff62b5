"""The paper's everyday-object dataset (EOD) as novel procedural instances with hidden physical truth.

Ten objects (paper Sec. 4.2): black and white pan, knife, red and black screwdriver, spatula, red and
black hammer, pen, mug.  Each is a procedural instance with an index far outside any training set
(``10_000 + k``), so the network never saw its shape.  Like the paper's real objects, and unlike the
training set (scaled to random sizes across the category's range), each has one declared variant at the
generator's own metric size — a 19 cm screwdriver with a 26 mm handle, a 41 cm frying pan — so the
parts a person would grasp fit the YuMi-like gripper's 50 mm opening (tested).  Mugs and pans stand
upright (the generator's axis up); the others lie in their principal frame (flat side down); the cell
then drops each at a seeded yaw and lets it settle.  What the robot cannot see is drawn per object from
documented ranges (``conf/emulate/``):

* mass m ~ U(mass range of the object) × ``mass_scale`` (the paper's YuMi lifts at most 0.5 kg);
* friction μ ~ U(``friction``) (object side; the fingers' coefficient multiplies it, Bullet's rule);
* centre of mass: the uniform-density centroid moved towards the heavy part's centroid by a fraction
  α ~ U(``com_shift``) — heavy hammer heads and pan bodies; objects without a heavy part keep it.

The objects, their tasks and their masses are the catalog's (:data:`bakgrasp.catalog.EOD`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .. import catalog
from ..catalog import EOD, EODObject
from ..objects.generators import generate
from ..objects.prepare import prepare
from ..objects.sources import object_seed

EOD_INDEX = 10_000  # procedural index offset: never used by a training set


@dataclass(frozen=True)
class Instance:
    """The true shape of one EOD object in its resting frame (origin at the uniform-density centroid)."""

    name: str
    category: str
    variant: str
    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    part_names: tuple[str, ...]
    canonical: np.ndarray  # the vertices in the principal frame, as the training set's objects (voxel IoU)


def instance(name: str, seed: int, variant: str | None = None) -> Instance:
    """The EOD object ``name``: its variant (or ``variant``, e.g. a category's held-out one) generated with
    index ``EOD_INDEX + k`` at the generator's metric size, repaired and put in its principal frame like
    every ingested object (:func:`bakgrasp.objects.prepare.prepare` with ``scale="source"``), then, for
    upright objects, turned so the generator's z axis (a mug's or pan's axis of revolution, base at the
    bottom) points up."""
    obj = EOD[name]
    rng = np.random.default_rng(object_seed(seed, obj.category, EOD_INDEX + list(EOD).index(name)))
    variant = variant or obj.variant
    g = generate(obj.category, rng, variant)
    prep = prepare(g.mesh, g.face_part, obj.category, rng, scale="source", units="m")
    V = canonical = np.asarray(prep.mesh.vertices, dtype=np.float64)
    if obj.upright:
        axis = prep.rotation @ np.array([0.0, 0.0, 1.0])
        R, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [axis])
        V = R.apply(V)
    return Instance(
        name,
        obj.category,
        variant,
        V,
        np.asarray(prep.mesh.faces),
        np.asarray(prep.face_part),
        catalog.get(obj.category).parts,
        canonical,
    )


@dataclass(frozen=True)
class Physics:
    """The hidden physical truth of one object (object frame: the dataset's principal frame)."""

    mass: float
    friction: float
    com: np.ndarray  # [3]


def sample_physics(
    obj: EODObject,
    vertices: np.ndarray,
    faces: np.ndarray,
    face_part: np.ndarray,
    part_names: tuple[str, ...],
    rng: np.random.Generator,
    friction: tuple[float, float],
    mass_scale: float,
    com_shift: tuple[float, float],
) -> Physics:
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    com = np.asarray(mesh.center_mass if mesh.is_volume else mesh.centroid, dtype=np.float64)
    mass = float(rng.uniform(*obj.mass)) * float(mass_scale)
    mu = float(rng.uniform(*friction))
    alpha = float(rng.uniform(*com_shift))
    if obj.heavy_part is not None:
        pid = part_names.index(obj.heavy_part)
        sel = face_part == pid
        if sel.any():
            tri = vertices[faces[sel]]
            area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            part_c = (tri.mean(axis=1) * area[:, None]).sum(0) / max(area.sum(), 1e-12)
            com = com + alpha * (part_c - com)
    return Physics(mass=mass, friction=mu, com=com)
