"""The baselines a score is set beside: label transfer by nearest neighbours, with nothing learnt.

* **grasp transfer** (:class:`GraspTransfer`) — per task, the ``m`` training objects most similar to the test
  object by voxel IoU (among those the task applies to; for ξ among all); each test grasp takes the mean label
  of its ``k`` nearest grasps on them in the grasp encoding.  k = m = 1 is the nearest-neighbour transfer the
  reports have always shown (``baseline``); the soft one (``grasp_knn``) takes the (k, m) best on the
  validation split.
* **local geometry** (:class:`LocalGeometry`, ``local_knn``) — each test grasp takes the mean label of the
  ``k`` training grasps, over all training objects, whose gripper-frame occupancy around the contact is
  nearest: what the local shape alone predicts, with no object matching and no network.

Both use only geometry and the training labels, never the test object's parts.  :func:`choose_knn` picks k
(and m) on the validation split: for ξ the lowest mean RMSE over ξ1–ξ3, for ζ the highest pooled MAP.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree
from sklearn.decomposition import PCA

from .. import catalog
from ..grasp import Grasps, encode
from .baselines import Ranked, iou_matrix, nearest_labels, prefix_means
from .dataset import Shards

KS = (1, 4, 16, 64)  # the soft k-NN baselines' neighbour counts, chosen on the validation split
POOLS = (1, 4, 16)  # the grasp-transfer baseline's pooled training objects (most similar by voxel IoU)
LOCAL_SIZE = 0.05  # m: the local-geometry descriptor's cube around the contact, in the gripper frame
LOCAL_SAMPLES = 5  # occupancy samples per side of that cube
LOCAL_DIMS = 12  # PCA dimensions the local descriptors are searched in
LOCAL_PER_OBJECT = 300  # training grasps per object in the local-geometry database (seeded draw)


def _features(shards: Shards, i: int, d_scale: float) -> np.ndarray:
    rows = shards.rows(i)
    return encode(shards.x[rows], np.asarray(shards.objects[i]["transform"]), shards.resolution, d_scale)


def _query(tree: cKDTree, feats: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(distances [N, k], indices [N, k]) of the ``k`` nearest (fewer when the tree holds fewer)."""
    k = min(k, tree.n)
    d, j = tree.query(feats, k=k, workers=-1)
    return (d[:, None], j[:, None]) if k == 1 else (d, j)


class GraspTransfer:
    """Soft k-NN label transfer (:mod:`.baselines`): per task, the ``m`` training objects most similar to the
    query object by voxel IoU among those the task applies to (for ξ: among all); each query grasp takes the
    mean label of its ``k`` nearest grasps on them in the grasp encoding (grid-normalised position, approach
    normal, ψ/π, d·d_scale: :func:`bakgrasp.grasp.encode`).  k = m = 1 is nearest-neighbour transfer."""

    def __init__(self, shards: Shards, train: list[int], queries: list[int], d_scale: float, kmax: int = max(KS)):
        self.shards, self.train, self.d_scale, self.kmax = shards, train, d_scale, kmax
        self.iou = iou_matrix(np.asarray(shards.voxels[queries]) > 0, np.asarray(shards.voxels[train]) > 0)
        self.row = {i: r for r, i in enumerate(queries)}
        self.has_task = np.array([(np.asarray(shards.zeta[shards.rows(j)]) >= 0).any(axis=0) for j in train])
        self._db: dict[int, tuple[cKDTree, np.ndarray, np.ndarray]] = {}

    def nearest(self, i: int) -> float:
        """The query object's voxel IoU with its most similar training object."""
        return float(self.iou[self.row[i]].max())

    def _labels(self, j: int) -> tuple[cKDTree, np.ndarray, np.ndarray]:
        if j not in self._db:
            rows = self.shards.rows(j)
            zeta = np.clip(np.asarray(self.shards.zeta[rows], dtype=np.float64), 0, 1)
            self._db[j] = (cKDTree(_features(self.shards, j, self.d_scale)), zeta, np.asarray(self.shards.xi[rows]))
        return self._db[j]

    def neighbours(
        self, i: int, pools: tuple[int, ...], tasks: tuple[int, ...] | None = None
    ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """{m: (ζ labels [N, kmax, 6] (0 for a task no training object carries, or not among ``tasks``), ξ
        labels [N, kmax, 3])}: each grasp of query object ``i``'s nearest grasps on its ``m`` most similar
        training objects, nearest first (the searches shared between the pools)."""
        feats = _features(self.shards, i, self.d_scale)
        order = np.argsort(-self.iou[self.row[i]], kind="stable")
        found: dict[int, tuple[np.ndarray, np.ndarray]] = {}

        def pooled(objs: list[int], column: Callable[[int], np.ndarray]) -> np.ndarray:
            for j in objs:
                if j not in found:
                    found[j] = _query(self._labels(j)[0], feats, self.kmax)
            return nearest_labels([found[j][0] for j in objs], [column(j)[found[j][1]] for j in objs], self.kmax)

        out = {}
        for m in pools:
            xi = pooled([self.train[r] for r in order[:m]], lambda j: self._labels(j)[2])
            zeta = np.zeros((len(feats), xi.shape[1], len(catalog.TASKS)))
            for t in range(len(catalog.TASKS)) if tasks is None else tasks:
                objs = [self.train[r] for r in order[self.has_task[order, t]][:m]]
                if objs:
                    zeta[:, :, t] = pooled(objs, lambda j, t=t: self._labels(j)[1][:, t : t + 1])[:, :, 0]
            out[m] = (zeta, xi)
        return out


def local_descriptor(
    voxels: np.ndarray,
    transform: np.ndarray,
    x: np.ndarray,
    d_scale: float,
    size: float = LOCAL_SIZE,
    n: int = LOCAL_SAMPLES,
) -> np.ndarray:
    """[N, n³ + 1]: the object's occupancy sampled (trilinear) on an n × n × n lattice of a ``size`` cube
    centred on each grasp's contact point and aligned with its gripper frame (pad width, closing, approach),
    and the standoff d·d_scale — the local geometry the fingers meet, with nothing of the network."""
    g = Grasps.from_array(x)
    ax = np.linspace(-size / 2, size / 2, n)
    off = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = g.point[:, None, :] + np.einsum("nij,kj->nki", g.rotations(), off)
    T = np.asarray(transform, dtype=np.float64)
    u = pts @ T[:3, :3].T + T[:3, 3] - 0.5  # cell (i, j, k) has its centre at u = i + ½
    occ = ndimage.map_coordinates(np.asarray(voxels, np.float32), u.reshape(-1, 3).T, order=1, mode="constant")
    return np.concatenate([occ.reshape(len(x), -1), (g.standoff * d_scale)[:, None]], axis=1)


class LocalGeometry:
    """Soft k-NN from the local geometry alone: each query grasp takes the mean label of the ``k`` training
    grasps whose :func:`local_descriptor` is nearest (after a PCA to ``LOCAL_DIMS``), pooled over every
    training object (for ζ_t: those task t applies to) — no object matching, no network."""

    def __init__(self, shards: Shards, train: list[int], d_scale: float, seed: int, kmax: int = max(KS)):
        self.shards, self.d_scale, self.kmax = shards, d_scale, kmax
        rng = np.random.default_rng(seed)
        desc, zeta, xi = [], [], []
        for j in train:
            rows = shards.rows(j)
            count = rows.stop - rows.start
            pick = np.sort(rng.choice(count, size=min(LOCAL_PER_OBJECT, count), replace=False))
            desc.append(self._describe(j, pick))
            zeta.append(np.asarray(shards.zeta[rows])[pick])
            xi.append(np.asarray(shards.xi[rows])[pick])
        d = np.concatenate(desc)
        self.pca = PCA(n_components=min(LOCAL_DIMS, d.shape[1], len(d)), random_state=seed).fit(d)
        z = self.pca.transform(d)
        self.zeta, self.xi = np.concatenate(zeta).astype(np.float64), np.concatenate(xi)
        self.tree = cKDTree(z)
        applies = self.zeta >= 0
        self.task_trees = {
            t: (cKDTree(z[applies[:, t]]), np.nonzero(applies[:, t])[0])
            for t in range(self.zeta.shape[1])
            if applies[:, t].any()
        }

    def _describe(self, j: int, pick: np.ndarray | None = None) -> np.ndarray:
        x = np.asarray(self.shards.x[self.shards.rows(j)])
        x = x if pick is None else x[pick]
        vox = np.asarray(self.shards.voxels[j]) > 0
        return local_descriptor(vox, np.asarray(self.shards.objects[j]["transform"]), x, self.d_scale)

    def neighbours(self, i: int, tasks: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(ζ labels [N, kmax, 6] (0 for a task not among ``tasks``), ξ labels [N, kmax, 3]) of query object
        ``i``'s grasps, nearest first."""
        z = self.pca.transform(self._describe(i))
        _, j = _query(self.tree, z, self.kmax)
        xi = self.xi[j]
        zeta = np.zeros((len(z), j.shape[1], self.zeta.shape[1]))
        for t, (tree, idx) in self.task_trees.items():
            if tasks is not None and t not in tasks:
                continue
            _, jt = _query(tree, z, self.kmax)
            zeta[:, : jt.shape[1], t] = self.zeta[idx[jt], t]
        return zeta, xi


def applicable(shards: Shards, i: int) -> tuple[int, ...]:
    """The tasks that apply to object ``i`` (its labels not masked): the only ones any metric reads."""
    return tuple(int(t) for t in np.nonzero((np.asarray(shards.zeta[shards.rows(i)]) >= 0).any(axis=0))[0])


def choose_knn(transfer: GraspTransfer, local: LocalGeometry, shards: Shards, val: list[int]) -> dict:
    """The validation split's choice for each soft baseline: for ξ the (k, m) of the lowest mean RMSE over
    ξ1–ξ3, for ζ the (k, m) of the highest MAP over the pooled applicable (grasp, task) pairs; each with the
    whole grid's validation scores."""
    sq: dict[tuple, np.ndarray] = {}
    ys: dict[tuple, list] = {}
    ss: dict[tuple, list] = {}
    n = 0
    for i in val:
        rows = shards.rows(i)
        xi, zeta = np.asarray(shards.xi[rows]), np.asarray(shards.zeta[rows])
        mask = zeta >= 0
        n += len(xi)
        tasks = applicable(shards, i)
        found = [(("grasp_knn", m), v) for m, v in transfer.neighbours(i, POOLS, tasks).items()]
        found.append((("local_knn", None), local.neighbours(i, tasks)))
        for (name, m), (zl, xl) in found:
            zm, xm = prefix_means(zl, KS), prefix_means(xl, KS)
            for k in KS:
                key = (name, m, k)
                sq[key] = sq.get(key, 0.0) + ((xm[k] - xi) ** 2).sum(axis=0)
                ys.setdefault(key, []).append(zeta[mask])
                ss.setdefault(key, []).append(zm[k][mask])
    grid = [
        {
            "baseline": name,
            "m": m,
            "k": k,
            "val_rmse": float(np.sqrt(sq[(name, m, k)] / max(n, 1)).mean()),
            "val_MAP": Ranked(np.concatenate(ys[(name, m, k)]), np.concatenate(ss[(name, m, k)])).metrics()[1],
        }
        for name, m, k in sq
    ]
    out = {}
    for name in ("grasp_knn", "local_knn"):
        mine = [g for g in grid if g["baseline"] == name]
        best_xi = min(mine, key=lambda g: g["val_rmse"])
        best_zeta = max(mine, key=lambda g: -1.0 if g["val_MAP"] is None else g["val_MAP"])
        out[name] = {
            "xi": {"k": best_xi["k"], "m": best_xi["m"]},
            "zeta": {"k": best_zeta["k"], "m": best_zeta["m"]},
            "grid": mine,
        }
    return out


class Baselines:
    """Every baseline of one evaluation, their soft ones' k (and m) chosen on the validation split
    (:func:`choose_knn`; without a validation split k = m = 1)."""

    NAMES = ("nearest", "grasp_knn", "local_knn")

    def __init__(self, shards: Shards, train: list[int], val: list[int], test: list[int], d_scale: float, seed: int):
        self.transfer = GraspTransfer(shards, train, [*val, *test], d_scale)
        self.local = LocalGeometry(shards, train, d_scale, seed)
        one = {"xi": {"k": 1, "m": 1}, "zeta": {"k": 1, "m": 1}, "grid": []}
        self.choice = choose_knn(self.transfer, self.local, shards, val) if val else {n: one for n in self.NAMES[1:]}

    def nearest(self, i: int) -> float:
        return self.transfer.nearest(i)

    def predict(self, i: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{baseline: (ζ̂ [N, 6], ξ̂ [N, 3])} for query object ``i``."""
        g, loc = self.choice["grasp_knn"], self.choice["local_knn"]
        tasks = applicable(self.transfer.shards, i)
        pools = self.transfer.neighbours(i, tuple(sorted({1, g["zeta"]["m"], g["xi"]["m"]})), tasks)
        zl, xl = self.local.neighbours(i, tasks)
        return {
            "nearest": (pools[1][0][:, 0], pools[1][1][:, 0]),
            "grasp_knn": (
                prefix_means(pools[g["zeta"]["m"]][0], [g["zeta"]["k"]])[g["zeta"]["k"]],
                prefix_means(pools[g["xi"]["m"]][1], [g["xi"]["k"]])[g["xi"]["k"]],
            ),
            "local_knn": (
                prefix_means(zl, [loc["zeta"]["k"]])[loc["zeta"]["k"]],
                prefix_means(xl, [loc["xi"]["k"]])[loc["xi"]["k"]],
            ),
        }
