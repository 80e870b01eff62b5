"""One PyBullet client per worker process, reused across grasps and objects.

The object is a static body (mass 0) with its exact triangle mesh (``GEOM_FORCE_CONCAVE_TRIMESH``), at the
origin of the world in its own object frame; the gripper (physics path only) is a dynamic multibody.
Objects are swapped with ``removeBody`` (never ``resetSimulation``, which would invalidate shape ids).
Ray batches are split into chunks of at most 8,192 rays (``rayTestBatch`` silently drops rays past
16,384).
"""

from __future__ import annotations

import hashlib
import os
import tempfile

import numpy as np

from ..io import import_pybullet, quiet_stdout

RAY_CHUNK = 8192

_WORLD: "SimWorld | None" = None


class SimulationError(RuntimeError):
    """PyBullet refused an object (the message says why); the stage records it and goes on."""


class BulletClient:
    """One PyBullet DIRECT client: ``p`` (the module) and ``cid``; ``close`` (or leaving a ``with``)
    disconnects it, and does nothing when it is already gone."""

    def __init__(self) -> None:
        p = self.p = import_pybullet()
        with quiet_stdout():
            self.cid = p.connect(p.DIRECT)
        if self.cid < 0:
            raise SimulationError("could not start a PyBullet DIRECT client")

    def close(self) -> None:
        try:
            self.p.disconnect(physicsClientId=self.cid)
        except Exception:  # noqa: BLE001 — already gone
            pass

    def __enter__(self) -> "BulletClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


SHAPES_KEPT = 4  # collision shapes a world keeps for reloading (PyBullet cannot free a used one anyway)


class SimWorld(BulletClient):
    def __init__(self) -> None:
        super().__init__()
        p = self.p
        p.setGravity(0, 0, 0, physicsClientId=self.cid)
        self.body: int | None = None
        self.triangles: np.ndarray | None = None  # [T, 3, 3] of the loaded object
        self.face_normals: np.ndarray | None = None  # [T, 3]
        self.unique_vertices: np.ndarray | None = None  # [V, 3]: the triangles' distinct corners
        self.vertex_faces: np.ndarray | None = None  # [T, 3] indices into unique_vertices
        self._shapes: dict[str, tuple] = {}  # geometry key → (collision shape id, the four arrays above)
        self._gripper: dict[str, int] = {}

    # ------------------------------------------------------------------ object

    def load_object(self, vertices: np.ndarray, faces: np.ndarray, friction: float = 0.5) -> int:
        """The object as a static concave-mesh body (any loaded one is removed first).  The collision shapes
        of the last :data:`SHAPES_KEPT` geometries are kept: loading one of them again (a session's repeated
        checks; a screened mesh and its copy, in turn) makes only the body."""
        p = self.p
        self.clear_object()
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        f = np.ascontiguousarray(faces, dtype=np.int32).ravel()
        if len(v) == 0 or len(f) == 0 or not np.isfinite(v).all():
            raise SimulationError("empty or non-finite mesh")
        key = hashlib.blake2b(v.tobytes() + b"|" + f.tobytes(), digest_size=16).hexdigest() + str(v.shape)
        if key not in self._shapes:
            if len(self._shapes) >= SHAPES_KEPT:
                self._shapes.pop(next(iter(self._shapes)))  # the oldest
            self._shapes[key] = (self._collision_shape(v, f), *_geometry(v, f))
        shape, *geometry = self._shapes[key]
        body = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape, physicsClientId=self.cid)
        if body < 0:
            raise SimulationError("PyBullet could not create the object body")
        p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=self.cid)
        self.body = body
        self.triangles, self.face_normals, self.unique_vertices, self.vertex_faces = geometry
        return body

    def _collision_shape(self, v: np.ndarray, f: np.ndarray) -> int:
        # the replaced shape stays: PyBullet refuses removeCollisionShape once a body has used it ("it is
        # used"), even after removeBody
        p = self.p
        shape = p.createCollisionShape(
            p.GEOM_MESH,
            vertices=v.tolist(),
            indices=f.tolist(),
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=self.cid,
        )
        if shape < 0:
            raise SimulationError(
                f"PyBullet could not build a collision shape from {len(v)} vertices / {len(f) // 3} faces"
            )
        return shape

    def clear_object(self) -> None:
        if self.body is not None:
            self.p.removeBody(self.body, physicsClientId=self.cid)
            self.body = None
            self.triangles = self.face_normals = self.unique_vertices = self.vertex_faces = None

    # ------------------------------------------------------------------ rays

    def ray_batch(
        self, origins: np.ndarray, directions: np.ndarray, lengths: np.ndarray | float, points: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Rays against the object: (hit distance [M] (inf = miss), hit points [M,3], outward-or-inward hit
        normals [M,3]); ``points=False`` skips the last two (cheaper)."""
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        dvec = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        L = np.broadcast_to(np.asarray(lengths, dtype=np.float64), (len(o),))
        ends = o + dvec * L[:, None]
        M = len(o)
        ids = np.empty(M, dtype=np.int64)
        frac = np.empty(M, dtype=np.float64)
        pts = np.empty((M, 3)) if points else None
        nrm = np.empty((M, 3)) if points else None
        for i in range(0, M, RAY_CHUNK):
            res = self.p.rayTestBatch(
                o[i : i + RAY_CHUNK],
                ends[i : i + RAY_CHUNK],  # numpy in: no list copy
                physicsClientId=self.cid,
            )
            j = i + len(res)
            ids[i:j] = [r[0] for r in res]
            frac[i:j] = [r[2] for r in res]
            if points:
                pts[i:j] = [r[3] for r in res]
                nrm[i:j] = [r[4] for r in res]
        hit = ids == (self.body if self.body is not None else -2)
        dist = np.where(hit, frac * L, np.inf)
        if points:
            pts[~hit] = np.nan
            nrm[~hit] = np.nan
        return dist, pts, nrm

    # ------------------------------------------------------------------ gripper (physics path)

    def gripper(self, urdf: str) -> int:
        """The gripper body for ``urdf`` (loaded once per client and reused)."""
        if urdf in self._gripper:
            return self._gripper[urdf]
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
            f.write(urdf)
            path = f.name
        try:
            gid = self.p.loadURDF(path, useFixedBase=False, physicsClientId=self.cid)
        finally:
            os.unlink(path)
        self._gripper[urdf] = gid
        return gid


def world() -> SimWorld:
    """This process's client (created on first use)."""
    global _WORLD
    if _WORLD is None:
        _WORLD = SimWorld()
    return _WORLD


def _geometry(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, ...]:
    """(triangles [T, 3, 3], outward unit normals by winding [T, 3], distinct corners [V, 3], faces into
    them [T, 3]) — the geometry of the kinematic path's exact sweep tests."""
    tris = v[f.reshape(-1, 3)]
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normals = cross / np.maximum(np.linalg.norm(cross, axis=1, keepdims=True), 1e-300)
    verts, inv = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    return tris, normals, verts, inv.reshape(-1, 3)
