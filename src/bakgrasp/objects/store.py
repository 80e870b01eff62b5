"""The object data contract: one ``data/objects/<object_id>.npz`` per object.

======================  ===============  ===================================================
key                     dtype / shape    meaning
======================  ===============  ===================================================
vertices                float64 [V,3]    metres, principal-axis frame, centre of mass at 0
faces                   int32 [F,3]      outward (counter-clockwise) triangles, watertight
face_part               int16 [F]        index into ``part_names``; −1 = unlabelled
part_names              str [P]          the category's parts (``bakgrasp.catalog``)
labelled                bool             False → task labels are masked downstream
category, source,       str              category name; procedural|files|shapenet;
variant, source_path                     generator variant or file stem; origin
scale                   float64          metres per source unit applied
volume                  float64          m³
center_mass             float64 [3]      m (≈ 0 by construction)
inertia                 float64 [3,3]    about the centre of mass, per unit density
voxels                  uint8 [R,R,R]    occupancy (1 = cell meets the solid)
voxel_transform         float64 [4,4]    object frame → voxel coordinates (``u = T·[x,1]``)
params_hash             str              hash of the config sections that made the file
repairs                 str [K]          repairs applied on the way in
======================  ===============  ===================================================

Files contain no pickled objects: they load with ``allow_pickle=False``.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..errors import BadData, MissingInput
from ..io import read_json, write_npz

ARRAY_KEYS = (
    "vertices",
    "faces",
    "face_part",
    "part_names",
    "center_mass",
    "inertia",
    "voxels",
    "voxel_transform",
    "repairs",
)
SCALAR_KEYS = (
    "object_id",
    "category",
    "source",
    "variant",
    "source_path",
    "labelled",
    "scale",
    "volume",
    "params_hash",
    "seed",
)


@dataclass
class ObjectRecord:
    object_id: str
    category: str
    source: str
    variant: str
    source_path: str
    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    part_names: tuple[str, ...]
    labelled: bool
    scale: float
    volume: float
    center_mass: np.ndarray
    inertia: np.ndarray
    voxels: np.ndarray
    voxel_transform: np.ndarray
    params_hash: str = ""
    seed: int = -1
    repairs: tuple[str, ...] = field(default_factory=tuple)

    @property
    def mesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @property
    def extents(self) -> np.ndarray:
        return self.vertices.max(0) - self.vertices.min(0)

    def save(self, path: str | Path) -> None:
        arrays = dict(
            vertices=np.asarray(self.vertices, np.float64),
            faces=np.asarray(self.faces, np.int32),
            face_part=np.asarray(self.face_part, np.int16),
            part_names=np.asarray(self.part_names, dtype=str),
            center_mass=np.asarray(self.center_mass, np.float64),
            inertia=np.asarray(self.inertia, np.float64),
            voxels=np.asarray(self.voxels, np.uint8),
            voxel_transform=np.asarray(self.voxel_transform, np.float64),
            repairs=np.asarray(list(self.repairs), dtype=str),
        )
        for k in SCALAR_KEYS:
            arrays[k] = np.asarray(getattr(self, k))
        write_npz(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "ObjectRecord":
        if not Path(path).is_file():
            raise MissingInput(f"{path} is missing: run the ingest stage first")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in ARRAY_KEYS + SCALAR_KEYS if k not in z.files]
                if missing:
                    raise BadData(f"{path}: not a bakgrasp object file (missing keys: {', '.join(missing)})")
                d = {k: z[k] for k in z.files}
        except (OSError, EOFError, zipfile.BadZipFile, ValueError) as exc:  # truncated/corrupt zip
            if isinstance(exc, BadData):
                raise
            raise BadData(f"{path}: unreadable object file ({exc})") from exc
        kw = {k: d[k].item() for k in SCALAR_KEYS}
        kw.update({k: d[k] for k in ARRAY_KEYS})
        kw["voxels"] = kw["voxels"].astype(bool)
        kw["part_names"] = tuple(str(p) for p in kw["part_names"])
        kw["repairs"] = tuple(str(r) for r in kw["repairs"])
        kw["labelled"] = bool(kw["labelled"])
        return cls(**kw)


def load_objects(folder: str | Path) -> list[ObjectRecord]:
    """Every object listed in ``<folder>/manifest.json``, in manifest order."""
    folder = Path(folder)
    manifest = read_json(folder / "manifest.json")
    return [ObjectRecord.load(folder / e["file"]) for e in manifest["objects"]]
