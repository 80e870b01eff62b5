"""What the planner looks at: a mesh file, a point cloud, or a depth image with its camera — read and checked.

* :class:`MeshObservation` — obj / stl / ply / off / glb, in its own frame and ``units`` (m, cm, mm or a
  factor to metres); z is taken as up (the network was trained with rotations about z).
* :class:`CloudObservation` — ply / pcd (open3d), in its frame and units; with ``table`` the cloud is a
  tabletop scene and the table plane is found and removed; without, the cloud is the object alone, resting
  on a horizontal support at its lowest point.  ``eye`` (the camera's position, if known) lets the
  reconstruction keep unseen space open.
* :class:`DepthObservation` — a 16-bit PNG in millimetres or a ``.npy`` in metres (0 or non-finite =
  missing), the intrinsics JSON ``{width, height, fx, fy, cx, cy}`` and the camera pose JSON (a 4 × 4
  optical-frame → world matrix, as a list of rows, or ``{"matrix": [...]}``; optical frame x right, y down,
  z forward).  The poses the planner returns are in that world frame.

Every observation has a ``digest`` (the files' bytes and the settings) that a grasp session stores, and
loading it raises :class:`~bakgrasp.errors.InputError` naming the file and what is wrong.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np
import trimesh
from pydantic import ValidationError

from ..errors import InputError, field_error
from ..pinhole import backproject
from ..schema import Intrinsics

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MESH_TYPES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")
CLOUD_TYPES = (".ply", ".pcd", ".xyz", ".pts")
MAX_EXTENT_M = 2.0  # a graspable object is smaller than this: beyond, the units are wrong
MAX_MESH_FACES = 200_000  # the kinematic approach's PyBullet mesh (2 M faces ran out of memory there)
MAX_FILE_BYTES = 256 << 20  # a mesh, cloud or depth file is read only below this size


def unit_scale(units: Union[str, float]) -> float:
    """Metres per file unit of ``units`` (m | cm | mm | a positive factor)."""
    if isinstance(units, str) and units in UNITS:
        return UNITS[units]
    try:
        s = float(units)
    except (TypeError, ValueError):
        raise InputError(f"units={units!r}: use m, cm, mm or a factor to metres") from None
    if not np.isfinite(s) or s <= 0:
        raise InputError(f"units={units!r}: the factor to metres must be positive")
    return s


def _file(path, kinds: tuple[str, ...], what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file ({what})")
    if p.suffix.lower() not in kinds:
        raise InputError(f"{p}: a {what} must be one of {', '.join(kinds)} (got {p.suffix or 'no extension'})")
    if p.stat().st_size > MAX_FILE_BYTES:
        raise InputError(
            f"{p}: {p.stat().st_size / 2**20:.0f} MiB: a {what} is read only below {MAX_FILE_BYTES >> 20} MiB"
        )
    return p


def _digest(*parts: Union[Path, str]) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.read_bytes() if isinstance(part, Path) else str(part).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _check_size(points: np.ndarray, path: Path, units) -> None:
    ext = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    if ext > MAX_EXTENT_M:
        raise InputError(
            f"{path}: {ext:.3g} m across in units={units!r}: an object to grasp is smaller than "
            f"{MAX_EXTENT_M:g} m — are the units right (e.g. units=mm)?"
        )


@dataclass(frozen=True)
class MeshObservation:
    path: Path
    units: Union[str, float] = "m"
    kind = "mesh"

    def check(self) -> "MeshObservation":
        _file(self.path, MESH_TYPES, "mesh")
        unit_scale(self.units)
        return self

    def load(self) -> trimesh.Trimesh:
        """The mesh in metres, in the file's frame."""
        p = _file(self.path, MESH_TYPES, "mesh")
        s = unit_scale(self.units)
        try:
            mesh = trimesh.load(p, force="mesh", process=False)  # unprocessed: trimesh would drop NaN vertices
        except Exception as exc:  # noqa: BLE001 — a corrupt or foreign file: say which
            raise InputError(f"{p}: not a readable mesh ({type(exc).__name__}: {str(exc)[:160]})") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError(f"{p}: the mesh has no triangles")
        bad = int((~np.isfinite(mesh.vertices).all(axis=1)).sum())
        if bad:
            raise InputError(f"{p}: {bad:,} of {len(mesh.vertices):,} vertices are NaN or infinite")
        if len(mesh.faces) > MAX_MESH_FACES:
            raise InputError(
                f"{p}: {len(mesh.faces):,} faces: the planner takes at most {MAX_MESH_FACES:,} "
                "(decimate it first, e.g. trimesh's simplify_quadric_decimation)"
            )
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices, np.float64) * s, mesh.faces, process=True)
        degenerate = len(mesh.faces) - int(mesh.nondegenerate_faces().sum())
        if degenerate == len(mesh.faces):
            raise InputError(f"{p}: all {len(mesh.faces):,} faces are degenerate (zero area)")
        _check_size(mesh.vertices, p, self.units)
        if mesh.area <= 0:
            raise InputError(f"{p}: the mesh has no surface area")
        return mesh

    @property
    def scale(self) -> float:
        return unit_scale(self.units)

    def digest(self) -> str:
        return _digest(Path(self.path), "mesh", self.scale)

    def describe(self) -> dict:
        return {"kind": self.kind, "path": str(self.path), "units": self.units, "digest": self.digest()}


@dataclass(frozen=True)
class CloudObservation:
    path: Path
    units: Union[str, float] = "m"
    table: bool = True
    eye: tuple[float, float, float] | None = None
    kind = "cloud"

    def check(self) -> "CloudObservation":
        _file(self.path, CLOUD_TYPES, "point cloud")
        unit_scale(self.units)
        return self

    def load(self) -> np.ndarray:
        """Points [M, 3] in metres, in the file's frame (non-finite points dropped)."""
        # lazy: open3d takes ~1 s to import; only meshing a cloud needs it
        import open3d as o3d

        p = _file(self.path, CLOUD_TYPES, "point cloud")
        pc = o3d.io.read_point_cloud(str(p))
        pts = np.asarray(pc.points, dtype=np.float64)
        pts = pts[np.isfinite(pts).all(axis=1)] * unit_scale(self.units)
        if len(pts) == 0:
            raise InputError(f"{p}: the point cloud is empty (or not a point cloud open3d can read)")
        if not self.table:
            _check_size(pts, p, self.units)
        return pts

    @property
    def scale(self) -> float:
        return unit_scale(self.units)

    def digest(self) -> str:
        return _digest(Path(self.path), "cloud", self.scale, self.table, self.eye)

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "path": str(self.path),
            "units": self.units,
            "table": self.table,
            "eye": self.eye,
            "digest": self.digest(),
        }


def read_intrinsics(path) -> Intrinsics:
    p = _file(path, (".json",), "intrinsics file")
    try:
        blob = json.loads(p.read_text())
    except Exception as exc:  # noqa: BLE001 — not JSON: one line naming the file
        raise InputError(f"{p}: not JSON ({str(exc).splitlines()[0][:160]})") from None
    try:
        return Intrinsics.model_validate(blob)
    except ValidationError as exc:  # the key that is missing or wrong
        raise InputError(f"{p}: {field_error(exc)} (intrinsics are {{width, height, fx, fy, cx, cy}})") from None
    except Exception as exc:  # noqa: BLE001 — not a mapping
        raise InputError(
            f"{p}: intrinsics must be {{width, height, fx, fy, cx, cy}} ({str(exc).splitlines()[0][:160]})"
        ) from None


def read_pose(path) -> np.ndarray:
    p = _file(path, (".json",), "camera pose file")
    try:
        blob = json.loads(p.read_text())
        T = np.asarray(blob["matrix"] if isinstance(blob, dict) else blob, dtype=np.float64)
    except Exception as exc:  # noqa: BLE001
        raise InputError(
            f'{p}: a camera pose is a 4×4 matrix (list of rows) or {{"matrix": ...}} ({type(exc).__name__})'
        ) from None
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"{p}: a camera pose is a finite 4×4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0 or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(f"{p}: the camera pose's rotation is not a rotation (or its last row is not 0 0 0 1)")
    return T


def read_depth(path) -> np.ndarray:
    """Depth [H, W] in metres (0 = missing) from a 16-bit PNG in mm or a .npy in m."""
    p = _file(path, (".png", ".npy"), "depth image")
    if p.suffix.lower() == ".npy":
        try:
            d = np.load(p, allow_pickle=False).astype(np.float64)
        except Exception as exc:  # noqa: BLE001
            raise InputError(f"{p}: not a readable .npy depth image ({type(exc).__name__})") from None
    else:
        # lazy: open3d takes ~1 s to import; only meshing a cloud needs it
        import open3d as o3d

        img = np.asarray(o3d.io.read_image(str(p)))
        if img.size == 0:
            raise InputError(f"{p}: not a readable PNG")
        if img.dtype != np.uint16:
            raise InputError(f"{p}: a PNG depth image is 16-bit in millimetres (got {img.dtype})")
        d = img.astype(np.float64) / 1000.0
    if d.ndim != 2:
        raise InputError(f"{p}: a depth image is 2-D, got shape {d.shape}")
    d[~np.isfinite(d)] = 0.0
    if not (d > 0).any():
        raise InputError(f"{p}: the depth image has no valid pixels")
    return d


@dataclass(frozen=True)
class DepthObservation:
    depth: Path
    intrinsics: Path
    camera_pose: Path
    kind = "depth"

    def check(self) -> "DepthObservation":
        _file(self.depth, (".png", ".npy"), "depth image")
        read_intrinsics(self.intrinsics)
        read_pose(self.camera_pose)
        return self

    def load(self) -> tuple[np.ndarray, np.ndarray]:
        """(world-frame points [M, 3] of the valid pixels, the camera's position in the world)."""
        d = read_depth(self.depth)
        K = read_intrinsics(self.intrinsics)
        T = read_pose(self.camera_pose)
        if d.shape != (K.height, K.width):
            raise InputError(
                f"{self.depth}: {d.shape[1]}×{d.shape[0]} px, the intrinsics {self.intrinsics} say {K.width}×{K.height}"
            )
        return backproject(d, K, T), T[:3, 3].copy()

    def digest(self) -> str:
        return _digest(Path(self.depth), Path(self.intrinsics), Path(self.camera_pose), "depth")

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "depth": str(self.depth),
            "intrinsics": str(self.intrinsics),
            "camera_pose": str(self.camera_pose),
            "digest": self.digest(),
        }


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """A depth image in memory (metres, 0 = missing) with its intrinsics and 4 × 4 camera pose (optical →
    world): what a camera driver hands over (and what the emulated cell renders)."""

    depth: np.ndarray
    intrinsics: Intrinsics
    camera_pose: np.ndarray
    kind = "depth"

    def check(self) -> "DepthFrame":
        d = np.asarray(self.depth)
        if d.shape != (self.intrinsics.height, self.intrinsics.width):
            raise InputError(
                f"depth frame: {d.shape[1] if d.ndim == 2 else d.shape}×… px, the intrinsics say "
                f"{self.intrinsics.width}×{self.intrinsics.height}"
            )
        if np.asarray(self.camera_pose).shape != (4, 4):
            raise InputError("depth frame: the camera pose must be 4×4")
        return self

    def load(self) -> tuple[np.ndarray, np.ndarray]:
        T = np.asarray(self.camera_pose, dtype=np.float64)
        return backproject(np.asarray(self.depth, dtype=np.float64), self.intrinsics, T), T[:3, 3].copy()

    def digest(self) -> str:
        pixels = hashlib.sha256(np.ascontiguousarray(self.depth, np.float64).tobytes()).hexdigest()
        return _digest(
            pixels, self.intrinsics.model_dump_json(), np.asarray(self.camera_pose, np.float64).round(9).tolist()
        )

    def describe(self) -> dict:
        return {"kind": "depth frame", "shape": list(np.shape(self.depth)), "digest": self.digest()}


Observation = Union[MeshObservation, CloudObservation, DepthObservation, DepthFrame]


def observe(
    mesh=None, cloud=None, depth=None, intrinsics=None, camera_pose=None, units="m", table=True, eye=None
) -> Observation:
    """One observation from the file arguments the CLI takes (exactly one of mesh, cloud, depth)."""
    given = [n for n, v in (("mesh", mesh), ("cloud", cloud), ("depth", depth)) if v is not None]
    if len(given) != 1:
        raise InputError(f"give exactly one of --mesh, --cloud, --depth (got {', '.join(given) or 'none'})")
    if mesh is not None:
        return MeshObservation(Path(mesh), units).check()
    if cloud is not None:
        return CloudObservation(
            Path(cloud), units, table, None if eye is None else tuple(float(v) for v in eye)
        ).check()
    missing = [n for n, v in (("--intrinsics", intrinsics), ("--camera-pose", camera_pose)) if v is None]
    if missing:
        raise InputError(f"a depth image needs {' and '.join(missing)} (the camera that took {depth})")
    return DepthObservation(Path(depth), Path(intrinsics), Path(camera_pose)).check()


def as_observation(obs) -> Observation:
    """An observation, or a path: a mesh or cloud file by its extension (.ply: a mesh when it has faces)."""
    if isinstance(obs, (MeshObservation, CloudObservation, DepthObservation, DepthFrame)):
        return obs.check()
    p = Path(obs)
    suf = p.suffix.lower()
    if suf == ".ply" and p.is_file():
        return (MeshObservation(p) if _ply_has_faces(p) else CloudObservation(p)).check()
    if suf in MESH_TYPES:
        return MeshObservation(p).check()
    if suf in CLOUD_TYPES:
        return CloudObservation(p).check()
    raise InputError(
        f"{p}: not a mesh ({', '.join(MESH_TYPES)}) or point cloud ({', '.join(CLOUD_TYPES)}); "
        "for a depth image pass a DepthObservation (depth, intrinsics, camera pose)"
    )


def _ply_has_faces(p: Path) -> bool:
    with open(p, "rb") as f:
        head = f.read(4096).split(b"end_header")[0]
    for line in head.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == b"element" and parts[1] == b"face":
            return int(parts[2]) > 0
    return False
