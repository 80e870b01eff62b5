"""Training samples from the shards: per object, its voxels and a sample of its grasps, randomly rotated.

Network frame.  A grasp (p, n, ψ, d) of an object becomes the feature vector of :func:`bakgrasp.grasp.encode`

    f = ( (u − c)/c,  n,  ψ/π,  d·d_scale ) ∈ R⁸,     u = T·p (voxel coordinates),  c = D/2

with T the object's voxel transform.  A rotation R about the grid centre (``rotation``: ``vertical`` —
about the object's z axis, the default; ``so3`` — uniform; ``none``) maps every quantity consistently:
u' = R(u − c) + c, n' = R n, the gripper's closing axis y' = R y so ψ' = atan2(y'·t²(n'), y'·t¹(n')) mod π
(t¹, t² the deterministic tangent frame that defines ψ = 0), d unchanged; the grid is resampled by nearest
neighbour: cell j of the rotated grid takes the cell at Rᵀ(j + ½ − c) + c of the original.  The grid
is fitted to the object's bounding box, so an elongated object rotated away from the axes loses its
extreme tips past the grid's faces (their grasps keep features outside [−1, 1]; the network sees the
border there).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ..errors import BadData, MissingInput, StaleInput
from ..grasp import encode
from ..io import file_sha, load_npy, read_json, require_finite

ROTATIONS = ("vertical", "so3", "none")


def random_rotation(kind: str, rng: np.random.Generator) -> np.ndarray:
    if kind == "none":
        return np.eye(3)
    if kind == "vertical":
        a = rng.uniform(0.0, 2.0 * np.pi)
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if kind == "so3":
        return Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    raise ValueError(f"train.rotation={kind!r} must be one of {ROTATIONS}")


def rotate_voxels(vox: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Nearest-neighbour resampling of a cubic grid [D, D, D] rotated by R about its centre."""
    D = vox.shape[0]
    if np.allclose(R, np.eye(3)):
        return vox.copy()
    if R[2, 2] == 1.0 and not (R[0, 2] or R[1, 2] or R[2, 0] or R[2, 1]):
        return _rotate_about_z(vox, R)
    c = D / 2.0
    idx = np.indices(vox.shape).reshape(3, -1).T + 0.5 - c  # cell centres, centred
    src = np.floor(idx @ R + c).astype(np.int64)  # Rᵀ·j for row vectors
    ok = ((src >= 0) & (src < D)).all(axis=1)
    out = np.zeros(D**3, dtype=vox.dtype)
    out[ok] = vox[src[ok, 0], src[ok, 1], src[ok, 2]]
    return out.reshape(vox.shape)


def _rotate_about_z(vox: np.ndarray, R: np.ndarray) -> np.ndarray:
    """:func:`rotate_voxels` for a rotation about the grid's z axis (the ``vertical`` augmentation): every
    z-slice moves alike, so the source cells are computed for one slice (D² instead of D³ points, by the
    same arithmetic) and gathered for all slices at once — the same grid, about 20× faster."""
    D = vox.shape[0]
    c = D / 2.0
    plane = np.indices((D, D)).reshape(2, -1).T + 0.5 - c
    idx = np.concatenate([plane, np.full((len(plane), 1), 0.5 - c)], axis=1)
    src = np.floor(idx @ R + c).astype(np.int64)[:, :2]
    ok = ((src >= 0) & (src < D)).all(axis=1)
    out = np.zeros((D * D, D), dtype=vox.dtype)
    out[ok] = vox[src[ok, 0], src[ok, 1], :]
    return out.reshape(vox.shape)


def load_index(folder: str | Path) -> dict[str, Any]:
    """The shards' ``index.json`` (the contract above); missing → :class:`MissingInput` naming the file."""
    path = Path(folder) / "index.json"
    if not path.exists():
        raise MissingInput(f"{path} is missing: run the shard stage first")
    return read_json(path)


class Shards:
    """The shard folder, memory-mapped and checked: every array present and readable, the lengths the index
    says, x and ξ finite (ξ in [0, 1]); a problem raises naming the file."""

    ARRAYS = ("voxels", "x", "xi", "zeta", "outcome", "contact_unsuitable")

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.index = load_index(self.folder)
        self.objects: list[dict[str, Any]] = self.index["objects"]
        for name in self.ARRAYS:
            setattr(self, name, load_npy(self.folder / f"{name}.npy"))
        self._check_digests()
        n = self.objects[-1]["stop"] if self.objects else 0
        for name in self.ARRAYS[1:]:
            if len(getattr(self, name)) != n:
                raise BadData(
                    f"{self.folder / (name + '.npy')}: {len(getattr(self, name))} rows where index.json "
                    f"lists {n} grasps: run the shard stage again"
                )
        if len(self.voxels) != len(self.objects):
            raise BadData(f"{self.folder / 'voxels.npy'}: {len(self.voxels)} grids for {len(self.objects)} objects")
        require_finite(str(self.folder / "x.npy"), self.x)
        require_finite(str(self.folder / "xi.npy"), self.xi, 0.0, 1.0)
        self.resolution = int(self.voxels.shape[1])

    def _check_digests(self) -> None:
        """Each array's bytes are the ones the shard stage wrote (``index.json``'s ``files``): an array
        copied in from another run, with the same row count, is refused."""
        for name, want in self.index.get("files", {}).items():
            got = file_sha(self.folder / name)
            if got != want:
                raise StaleInput(
                    f"{self.folder / name}: its content (sha256 {got}) is not what the shard stage "
                    f"wrote ({want}): run the shard stage again"
                )

    def split(self, name: str) -> list[int]:
        return [i for i, o in enumerate(self.objects) if o["split"] == name]

    def rows(self, i: int) -> slice:
        o = self.objects[i]
        return slice(o["start"], o["stop"])


class GraspDataset(torch.utils.data.Dataset):
    """Map-style: item k = object ``ids[k mod len(ids)]`` (``repeats`` passes per epoch): voxels [1, D, D, D],
    ``grasps`` sampled grasps' features [G, 8],
    ξ [G, 3], ζ [G, 6] (float; 0 where masked) and the task mask [G, 6].  Deterministic per
    (seed, epoch, item) — call :meth:`set_epoch` each epoch."""

    def __init__(
        self,
        shards: Shards,
        ids: list[int],
        grasps: int,
        rotation: str = "vertical",
        seed: int = 0,
        d_scale: float = 25.0,
        repeats: int = 1,
    ):
        if rotation not in ROTATIONS:
            raise ValueError(f"train.rotation={rotation!r} must be one of {ROTATIONS}")
        self.s, self.ids, self.grasps, self.rotation = shards, list(ids), int(grasps), rotation
        self.seed, self.d_scale, self.epoch, self.repeats = int(seed), float(d_scale), 0, max(int(repeats), 1)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.ids) * self.repeats

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        i = self.ids[k % len(self.ids)]
        rng = np.random.default_rng([self.seed, self.epoch, k])
        rows = self.s.rows(i)
        n = rows.stop - rows.start
        pick = np.sort(rng.choice(n, size=min(self.grasps, n), replace=False)) + rows.start
        if len(pick) < self.grasps:  # small tables: pad by repeating (same shapes in a batch)
            pick = np.concatenate([pick, rng.choice(pick, self.grasps - len(pick))])
        R = random_rotation(self.rotation, rng)
        vox = rotate_voxels(np.asarray(self.s.voxels[i]), R)
        T = np.asarray(self.s.objects[i]["transform"])
        feats = encode(self.s.x[pick], T, self.s.resolution, self.d_scale, R)
        zeta = np.asarray(self.s.zeta[pick])
        return dict(
            object=torch.tensor(i),
            voxels=torch.from_numpy(vox[None].astype(np.float32)),
            grasps=torch.from_numpy(feats),
            xi=torch.from_numpy(np.asarray(self.s.xi[pick], dtype=np.float32)),
            zeta=torch.from_numpy(np.clip(zeta, 0, 1).astype(np.float32)),
            mask=torch.from_numpy(zeta >= 0),
        )
