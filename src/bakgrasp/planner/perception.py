"""Perception of the emulated cell, with open3d: depth image → object mesh → scored grasp candidates.

1. **cloud** — back-project the noisy depth image (:mod:`.camera`) and crop it to the workspace above the
   table;
2. **table** — open3d ``segment_plane`` (RANSAC, seeded) on a 2 mm voxel-downsampled cloud, refitted by
   least squares on its inliers (:func:`refine_plane`: the same cloud always gives the same plane); the inliers
   and everything below the plane go;
3. **object** — open3d ``cluster_dbscan``; the largest cluster is the object;
4. **mesh** — a closed *height field over the table*: the object's top surface seen by the camera, its
   footprint extruded down to the table plane (cell size = largest extent / ``cells``, within
   [``cell_min``, ``cell_max``]).  One camera sees neither the bottom nor the far side; a tabletop object
   is closer to a height field than to anything a surface mesher makes of a partial view: measured on six
   EOD objects (``benchmarks/perception.py``), open3d's alpha shape took 0.04–25 s (the pan: 25 s) and was
   watertight on 3 of 6, Poisson 0.75–1.0 s and watertight on 2 of 6, the height field 3–8 ms and always
   closed (its volume is 1.4–10× the truth: overhangs are filled); cells nothing was seen in are filled
   from their neighbours but kept below the camera's lines of sight (:func:`free_space_bound`), so a
   mug's opening stays open;
5. **frame** — origin at the mesh's bounding-box centre, axes those of the world (the paper's footnote);
6. **voxels** — the dataset's 50³ occupancy (:func:`bakgrasp.objects.voxels.voxelize`);
7. **candidates** — the grasp space's ``points`` area-uniform surface points (not on the bottom face: that
   is the table) × its rolls × the robot's standoffs (0, 1.5, 3 cm: the paper cut 4 cm to 3 on the robot) =
   4,500 grasps (:meth:`bakgrasp.schema.GraspSpace.robot`); the approach of each is run kinematically on
   the reconstruction (:func:`bakgrasp.sim.kinematic.close_kinematic`) to place the palm; a downward
   approach whose gripper would reach into the table stops ``table_margin`` above it instead (its standoff
   grows, up to the largest standoff the network was trained on: :func:`stop_at_table`, what a robot's grasp planner
   does for flat objects);
   a candidate whose gripper (palm and open fingers at that pose) still reaches below the table plane is
   removed;
8. **scores** — the TOG-CNN's ξ̂1–ξ̂3 and ζ̂ for the task, all candidates in one call.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh
from scipy import ndimage

from .. import catalog
from ..grasp import Grasps, grid, to_world
from ..model import score_grasps
from ..objects.voxels import voxelize
from ..pinhole import backproject, camera_pose
from ..schema import CameraSettings, GraspSpace, GripperSpec, PerceptionSettings
from ..sim.kinematic import COLLISION, GRASP, close_kinematic
from ..sim.world import SimWorld


class PerceptionError(RuntimeError):
    """The scene could not be perceived (no table plane, no object); the message says which step failed."""


@dataclass
class Perception:
    origin: np.ndarray  # object frame origin in the world (bounding-box centre)
    mesh: trimesh.Trimesh  # reconstruction in the object frame
    plane: np.ndarray | None  # table plane (a, b, c, d), world, unit upward normal; None: no table (a mesh)
    voxels: np.ndarray
    transform: np.ndarray
    candidates: np.ndarray  # [N, 8] object frame (p, n, ψ, d)
    palm_offset: np.ndarray  # [N]
    keep: np.ndarray  # bool [N]: clear of the table and reachable on the reconstruction (first copy only)
    outcome: np.ndarray  # int8 [N]: the kinematic outcome on the reconstruction (sim.kinematic codes)
    clear: np.ndarray  # bool [N]: clear of the table and reachable (``keep`` without the grasp check)
    exact: np.ndarray | None = None  # bool [N]: the kinematic result is ``mesh``'s own (None: all are); False:
    # the screening mesh's (:func:`object_candidates`' ``screen_faces``) until :func:`verify` reruns it
    screen_faces: int = 0  # faces of the screening mesh (0: none; the candidates were closed on ``mesh``)
    xi: np.ndarray | None = None  # [N, 3]
    zeta: np.ndarray | None = None  # [N]
    cloud_points: int = 0
    seconds: dict[str, float] = field(default_factory=dict)


def refine_plane(P: np.ndarray, plane: np.ndarray, threshold: float, rounds: int = 5) -> np.ndarray:
    """Least-squares refit of a RANSAC plane on its inliers (|n·x + d| < threshold), repeated until the
    inlier set stops changing; unit normal pointing up.  open3d's multithreaded ``segment_plane`` can
    return another sample's plane when the machine is loaded, even seeded (isl-org/Open3D#7270; measured
    here: one mug scene's cloud changed by 8 points between two runs); the refit brings such starts to
    the same inlier set, so the same cloud gives the same plane."""
    plane = plane / np.linalg.norm(plane[:3])
    keep = None
    for _ in range(rounds):
        inl = np.abs(P @ plane[:3] + plane[3]) < threshold
        if keep is not None and np.array_equal(inl, keep) or inl.sum() < 3:
            break
        keep = inl
        c = P[inl].mean(axis=0)
        n = np.linalg.svd(P[inl] - c, full_matrices=False)[2][-1]
        plane = np.r_[n, -n @ c]
    return -plane if plane[2] < 0 else plane


def segment(points: np.ndarray, st: PerceptionSettings, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(object points [M, 3], table plane [4] with a unit upward normal) from a world-frame cloud."""
    # lazy: open3d takes ~1 s to import; only meshing a cloud needs it
    import open3d as o3d

    if st.workspace is None:
        m = np.isfinite(points).all(axis=1)
    else:
        lo, hi = np.asarray(st.workspace, np.float64).T
        m = ((points > lo) & (points < hi)).all(axis=1)
    if m.sum() < 100:
        where = "" if st.workspace is None else f" inside the workspace {[list(r) for r in st.workspace]}"
        raise PerceptionError(f"only {int(m.sum())} points{where}: too few to find a table and an object")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[m])).voxel_down_sample(st.downsample)
    # open3d's multithreaded voxel grid returns its points in no fixed order: sort them, so the seeded
    # RANSAC sees the same sequence every time (same seed → same plane → same object)
    D = np.asarray(pc.points)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(D[np.lexsort(D.T[::-1])]))
    o3d.utility.random.seed(int(seed) % (2**31))
    plane, _ = pc.segment_plane(st.plane_threshold, 3, st.plane_iterations)
    P = np.asarray(pc.points)
    plane = refine_plane(P, np.asarray(plane, dtype=np.float64), st.plane_threshold)
    if plane[2] < st.min_plane_normal_z:
        raise PerceptionError(f"the dominant plane is not a table (normal {plane[:3].round(3).tolist()})")
    dist = P @ plane[:3] + plane[3]
    above = (dist > st.above_plane) & (np.abs(dist) >= st.plane_threshold)
    if above.sum() < st.cluster_min_points:
        raise PerceptionError("nothing stands on the table")
    rest = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P[above]))
    labels = np.asarray(rest.cluster_dbscan(st.cluster_eps, st.cluster_min_points))
    if (labels >= 0).sum() == 0:
        raise PerceptionError("no object cluster above the table")
    big = np.bincount(labels[labels >= 0]).argmax()
    return P[above][labels == big], plane


def free_space_bound(
    points: np.ndarray,
    eye: np.ndarray,
    plane: np.ndarray,
    lo: np.ndarray,
    cell: float,
    shape: tuple[int, int],
    keep_off: float = 1.5,
    chunk: int = 4096,
) -> np.ndarray:
    """[nx, ny] upper bound on the surface height of each xy cell from what the camera saw through it: the
    segment from the eye to an observed point crosses free space, so a cell it passes over at height z has
    its surface below z.  Sampled every half cell from where the ray comes below the highest point to
    ``keep_off`` cells (in xy) before the point; +inf where no ray passes low."""
    n, d = plane[:3], plane[3]
    h = points @ n + d
    h_eye = float(eye @ n + d)
    ceiling = float(h.max()) + cell
    bound = np.full(shape, np.inf)
    for a in range(0, len(points), chunk):
        P, hp = points[a : a + chunk], h[a : a + chunk]
        V = P - eye
        lxy = np.linalg.norm(V[:, :2], axis=1)
        t0 = np.clip((h_eye - ceiling) / np.maximum(h_eye - hp, 1e-9), 0.0, 1.0)
        t1 = 1.0 - keep_off * cell / np.maximum(lxy, 1e-9)
        ok = t1 > t0
        if not ok.any():
            continue
        P, V, lxy, t0, t1 = P[ok], V[ok], lxy[ok], t0[ok], t1[ok]
        k = int(np.ceil(((t1 - t0) * lxy).max() / (0.5 * cell))) + 1
        t = t0[:, None] + (t1 - t0)[:, None] * np.linspace(0.0, 1.0, k)[None]  # [M, k]
        Q = eye + t[..., None] * V[:, None, :]
        ij = np.floor((Q[..., :2] - lo) / cell).astype(np.int64)
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < shape[0]) & (ij[..., 1] >= 0) & (ij[..., 1] < shape[1])
        np.minimum.at(bound, (ij[..., 0][inside], ij[..., 1][inside]), (Q @ n + d)[inside])
    return bound


def heightfield_mesh(
    points: np.ndarray, plane: np.ndarray, st: PerceptionSettings, eye: np.ndarray | None = None
) -> tuple[trimesh.Trimesh, np.ndarray]:
    """(closed mesh in the world, bool [F] bottom faces) of the height field of ``points`` over ``plane``.

    Heights h = n·x + d above the plane; per cell of the xy grid the highest point; holes of the footprint
    closed morphologically (cells meeting only at a corner joined) and filled with the nearest cell's height,
    capped, when the camera ``eye`` is given, by what it saw through the hole (:func:`free_space_bound`: a
    mug's opening stays open instead of getting a lid at rim height).  Corner heights are the highest of the
    adjacent cells; each occupied cell gives a top and a bottom quad, each boundary edge a vertical wall.
    """
    n, d = plane[:3], plane[3]
    h = points @ n + d
    xy = points[:, :2]
    ext = float(max(np.ptp(xy, axis=0).max(), h.max()))
    cell = float(np.clip(ext / st.cells, st.cell_min, st.cell_max))
    lo = xy.min(0) - 2 * cell
    ij = np.floor((xy - lo) / cell).astype(np.int64)
    nx, ny = ij.max(0) + 3
    top = np.full((nx, ny), -np.inf)
    np.maximum.at(top, (ij[:, 0], ij[:, 1]), h)
    occ = np.isfinite(top)
    filled = ndimage.binary_fill_holes(ndimage.binary_closing(occ, iterations=1) | occ)
    for _ in range(4):  # cells touching only at a corner would make a non-manifold vertex: join them
        a, b, c, e = filled[:-1, :-1], filled[1:, :-1], filled[:-1, 1:], filled[1:, 1:]
        d1, d2 = a & e & ~b & ~c, b & c & ~a & ~e
        if not (d1.any() or d2.any()):
            break
        filled[1:, :-1] |= d1
        filled[:-1, :-1] |= d2
    if (filled & ~occ).any():
        _, (ii, jj) = ndimage.distance_transform_edt(~occ, return_indices=True)
        fill = top[ii, jj]
        if eye is not None:
            fill = np.minimum(fill, free_space_bound(points, np.asarray(eye, np.float64), plane, lo, cell, top.shape))
        top = np.where(occ, top, fill)
    occ = filled
    top = np.where(occ, np.maximum(top, cell), -np.inf)
    # corner (a, b) is shared by cells (a-1..a, b-1..b)
    pad = np.pad(top, 1, constant_values=-np.inf)
    corner = np.maximum.reduce([pad[:-1, :-1], pad[1:, :-1], pad[:-1, 1:], pad[1:, 1:]])  # [nx+1, ny+1]
    used = np.isfinite(corner)
    idx = -np.ones(corner.shape, dtype=np.int64)
    idx[used] = np.arange(int(used.sum()))
    A, B = np.nonzero(used)
    nv = len(A)
    cx, cy = lo[0] + A * cell, lo[1] + B * cell
    top_v = np.stack([cx, cy, corner[A, B]], 1)
    bot_v = np.stack([cx, cy, np.zeros(nv)], 1)
    verts_h = np.concatenate([top_v, bot_v])  # (x, y, height)
    I, J = np.nonzero(occ)
    c00, c10, c11, c01 = idx[I, J], idx[I + 1, J], idx[I + 1, J + 1], idx[I, J + 1]
    faces = [np.stack([c00, c10, c11], 1), np.stack([c00, c11, c01], 1)]  # top, CCW from above
    bottom = [np.stack([c00, c11, c10], 1) + nv, np.stack([c00, c01, c11], 1) + nv]
    walls = []
    occ_p = np.pad(occ, 1)
    # boundary edges: (cell, neighbour) with the neighbour empty; the edge's corners ordered so the wall
    # faces outward
    for di, dj, e0, e1 in (
        (1, 0, (1, 0), (1, 1)),
        (-1, 0, (0, 1), (0, 0)),
        (0, 1, (1, 1), (0, 1)),
        (0, -1, (0, 0), (1, 0)),
    ):
        nb = occ_p[1 + I + di, 1 + J + dj]
        sel = ~nb
        a = idx[I[sel] + e0[0], J[sel] + e0[1]]
        b = idx[I[sel] + e1[0], J[sel] + e1[1]]
        walls += [np.stack([a, a + nv, b + nv], 1), np.stack([a, b + nv, b], 1)]
    F = np.concatenate(faces + bottom + walls)
    is_bottom = np.zeros(len(F), dtype=bool)
    n_top = 2 * len(I)
    is_bottom[n_top : 2 * n_top] = True
    # (x, y, height) → world: lift each vertex from its plane foot along the normal
    foot_z = -(d + n[0] * verts_h[:, 0] + n[1] * verts_h[:, 1]) / n[2]
    world = np.stack([verts_h[:, 0], verts_h[:, 1], foot_z], 1) + verts_h[:, 2:3] * n
    mesh = trimesh.Trimesh(world, F, process=False)
    return mesh, is_bottom


def simplify(mesh: trimesh.Trimesh, bottom: np.ndarray, max_faces: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """:func:`decimate` to at most ``max_faces`` faces; bottom faces are those facing down within 1 mm of the
    lowest vertex."""
    if len(mesh.faces) <= max_faces:
        return mesh, bottom
    out = decimate(mesh, max_faces)
    low = out.vertices[:, 2].min()
    bottom = (out.face_normals[:, 2] < -0.9) & (out.triangles[:, :, 2].max(axis=1) < low + 1e-3)
    return out, bottom


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Quadric decimation (open3d) to at most ``max_faces`` faces; the mesh itself when it has no more."""
    if len(mesh.faces) <= max_faces:
        return mesh
    # lazy: open3d takes ~1 s to import; only meshing a cloud or screening a large mesh needs it
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces))
    m = m.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    return trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles), process=False)


def gripper_boxes(spec: GripperSpec) -> np.ndarray:
    """Corners [24, 3] (gripper frame) of the palm and the two open fingers."""

    def corners(lo, hi):
        g = np.stack(np.meshgrid(*[[a, b] for a, b in zip(lo, hi)], indexing="ij"), -1)
        return g.reshape(-1, 3)

    o2, ft, fw, fl = spec.opening / 2, spec.finger_thickness, spec.finger_width / 2, spec.finger_length
    palm = corners(
        (-spec.palm_height / 2, -spec.palm_width / 2, -spec.palm_depth),
        (spec.palm_height / 2, spec.palm_width / 2, 0.0),
    )
    f0 = corners((-fw, o2, 0.0), (fw, o2 + ft, fl))
    f1 = corners((-fw, -o2 - ft, 0.0), (fw, -o2, fl))
    return np.concatenate([palm, f0, f1])


def table_clear(
    grasps_world: np.ndarray, palm_offset: np.ndarray, spec: GripperSpec, plane: np.ndarray, margin: float = 0.0
) -> np.ndarray:
    """bool [N]: the gripper (palm + open fingers, boxes) at each grasp's palm pose stays above the table
    plane (every corner's height ≥ ``margin``); boxes are convex, so their corners decide."""
    return gripper_clearance(grasps_world, palm_offset, spec, plane) >= margin


def gripper_clearance(
    grasps_world: np.ndarray, palm_offset: np.ndarray, spec: GripperSpec, plane: np.ndarray
) -> np.ndarray:
    """[N] height above the table plane of the gripper's lowest corner (palm + open fingers) at each pose."""
    g = Grasps.from_array(grasps_world)
    palm = g.poses(palm_offset)
    pts = to_world(palm[:, :3, :3], palm[:, :3, 3], gripper_boxes(spec))  # [N, 24, 3]
    return (pts @ plane[:3] + plane[3]).min(axis=1)


def stop_at_table(
    world: SimWorld,
    spec: GripperSpec,
    x: np.ndarray,
    res,
    origin: np.ndarray,
    plane: np.ndarray,
    st: PerceptionSettings,
    radius: float,
    max_standoff: float,
):
    """(grasps, kinematic result) with the approach stopped above the table: a grasp whose gripper would
    reach below ``table_margin`` at the contact pose and whose approach axis −n points down (n·up ≥
    ``table_stop_min_up``) is moved back along n by Δ = (margin − h_min) / (n·up) — its standoff grows
    d → d + Δ while d + Δ ≤ ``max_standoff`` (the training grid's largest) — and closed again on the reconstruction.
    The training data had
    no table; a robot grasps a knife lying flat with its fingertips just above the table, not through it.
    ``x`` and ``res`` are object-frame grasps [N, 8] and their :func:`close_kinematic` result; both are
    returned updated (copies) where a grasp moved.  Grasps differing only in a standoff below the stop
    become one grasp (:func:`first_occurrence` marks the copies)."""
    if not st.table_stop or len(x) == 0:
        return x, res
    g = Grasps.from_array(x)
    h = gripper_clearance(g.moved(origin).array(), res.palm_offset, spec, plane)
    up = g.unit_normals() @ plane[:3]
    delta = (st.table_margin - h) / np.maximum(up, 1e-9) + 1e-5
    move = (
        (h < st.table_margin)
        & (res.outcome != COLLISION)
        & (up >= st.table_stop_min_up)
        & (g.standoff + delta <= max_standoff)
    )
    if not move.any():
        return x, res
    idx = np.nonzero(move)[0]
    # every requested d below the stop lands on the same d + Δ; rounding to 1 µm makes them equal exactly
    d = g.standoff.copy()
    d[idx] = np.round(d[idx] + delta[idx], 6)
    x = g.replace(standoff=d).array()
    again = close_kinematic(world, spec, x[idx], radius)
    res = dataclasses.replace(res, **{f.name: getattr(res, f.name).copy() for f in dataclasses.fields(res)})
    for f in dataclasses.fields(res):
        getattr(res, f.name)[idx] = getattr(again, f.name)
    return x, res


def first_occurrence(x: np.ndarray) -> np.ndarray:
    """bool [N]: row i of ``x`` is not an exact copy of an earlier row."""
    first = np.zeros(len(x), dtype=bool)
    if len(x):
        first[np.unique(x, axis=0, return_index=True)[1]] = True
    return first


def feasible(
    res, grasps_world: np.ndarray, spec: GripperSpec, plane: np.ndarray, st: PerceptionSettings
) -> tuple[np.ndarray, np.ndarray]:
    """(clear, keep) bool [N] from the kinematic result on the reconstruction: *clear* = the gripper keeps
    ``table_margin`` from the table and the approach is not blocked before the fingers reach the point (no
    planner sends the gripper into the object); *keep* = clear and, with ``require_grasp``, both pads touch
    the reconstruction (outcome grasp with ≥ ``min_pad_hits`` pad rays per finger, not only a fingertip
    edge) — the geometric check grasp-candidate generators make."""
    clear = res.outcome != COLLISION
    if plane is not None:
        clear &= table_clear(grasps_world, res.palm_offset, spec, plane, st.table_margin)
    keep = clear.copy()
    if st.require_grasp:
        pad_hits = res.contact_mask[:, :, 1:].sum(axis=2)
        keep &= (res.outcome == GRASP) & (pad_hits >= st.min_pad_hits).all(axis=1)
    return clear, keep


def perceive(
    depth: np.ndarray,
    cam: CameraSettings,
    st: PerceptionSettings,
    spec: GripperSpec,
    world: SimWorld,
    seed: int,
    space: GraspSpace,
    model=None,
    task: str | None = None,
    device: str | torch.device = "cpu",
) -> Perception:
    """The whole pipeline of the module docstring on one depth image; ``model`` scores the candidates."""
    t0 = time.perf_counter()
    cloud = backproject(depth, cam.intrinsics, camera_pose(cam.eye, cam.target))
    return perceive_cloud(cloud, st, spec, world, seed, space, np.asarray(cam.eye, np.float64), model, task, device, t0)


def perceive_cloud(
    cloud: np.ndarray,
    st: PerceptionSettings,
    spec: GripperSpec,
    world: SimWorld,
    seed: int,
    space: GraspSpace,
    eye: np.ndarray | None = None,
    model=None,
    task: str | None = None,
    device: str | torch.device = "cpu",
    t0: float | None = None,
) -> Perception:
    """Steps 2–8 on a world-frame cloud of a tabletop scene; ``eye`` (the camera's position) caps the
    height field's unseen cells (``carve``)."""
    secs: dict[str, float] = {}
    t0 = time.perf_counter() if t0 is None else t0
    obj, plane = segment(cloud, st, seed)
    t1 = time.perf_counter()
    secs["segment"] = t1 - t0
    mesh_w, bottom = heightfield_mesh(obj, plane, st, eye if st.carve else None)
    mesh_w, bottom = simplify(mesh_w, bottom, st.max_faces)
    out = object_candidates(mesh_w, bottom, plane, st, spec, world, seed, space, secs, t1)
    out.cloud_points = len(obj)
    if model is not None:
        score(out, model, task, space, device)
    secs["total"] = time.perf_counter() - t0
    return out


def object_candidates(
    mesh_w: trimesh.Trimesh,
    bottom: np.ndarray,
    plane: np.ndarray | None,
    st: PerceptionSettings,
    spec: GripperSpec,
    world: SimWorld,
    seed: int,
    space: GraspSpace,
    secs: dict[str, float] | None = None,
    t1: float | None = None,
    screen_faces: int | None = None,
) -> Perception:
    """Steps 5–7 on an object mesh (world frame; ``bottom`` marks faces on the table, never sampled):
    the object frame, its voxels and the robot grid's candidates, approached and closed on the mesh and
    checked (stopped above and kept clear of the table ``plane``; no table when None).

    ``screen_faces`` (no table only): a mesh with more faces is *screened* — the candidates are sampled on
    it and its voxels made from it, but approached and closed on its :func:`decimate` copy (the approach
    costs time in proportion to the faces); ``exact`` marks them False, and :func:`verify` reruns any of
    them on the mesh itself before it is given to a robot."""
    secs = {} if secs is None else secs
    t1 = time.perf_counter() if t1 is None else t1
    origin = mesh_w.bounds.mean(axis=0)
    mesh = trimesh.Trimesh(mesh_w.vertices - origin, mesh_w.faces, process=False)
    vox, T = voxelize(mesh.vertices, mesh.faces, st.resolution, st.padding)
    t2 = time.perf_counter()
    secs["mesh_voxels"] = t2 - t1
    rng = np.random.default_rng(seed)
    area = mesh.area_faces * ~bottom
    robot = space.robot()
    fid = rng.choice(len(area), size=robot.points, p=area / area.sum())
    r1, r2 = rng.random(robot.points), rng.random(robot.points)
    s1 = np.sqrt(r1)
    tri = mesh.triangles[fid]
    pts = (1 - s1)[:, None] * tri[:, 0] + (s1 * (1 - r2))[:, None] * tri[:, 1] + (s1 * r2)[:, None] * tri[:, 2]
    x = grid(robot, pts, mesh.face_normals[fid]).array()
    if screen_faces is not None and plane is not None:
        raise ValueError("screening is for a mesh without a table (plane=None)")
    screen = mesh if screen_faces is None else decimate(mesh, screen_faces)
    world.load_object(screen.vertices, screen.faces)
    try:
        radius = float(np.linalg.norm(mesh.vertices, axis=1).max())
        res = close_kinematic(world, spec, x, radius)
        if plane is not None:
            x, res = stop_at_table(world, spec, x, res, origin, plane, st, radius, space.max_standoff)
    finally:
        world.clear_object()
    xw = Grasps.from_array(x).moved(origin).array()
    clear, keep = feasible(res, xw, spec, plane, st)
    first = first_occurrence(x)  # the table stop can map several grid standoffs onto one grasp
    clear &= first
    keep &= first
    secs["candidates"] = time.perf_counter() - t2
    return Perception(
        origin=origin,
        mesh=mesh,
        plane=plane,
        voxels=vox,
        transform=T,
        candidates=x,
        palm_offset=res.palm_offset,
        keep=keep,
        clear=clear,
        outcome=res.outcome,
        exact=None if screen is mesh else np.zeros(len(x), dtype=bool),
        screen_faces=0 if screen is mesh else len(screen.faces),
        seconds=secs,
    )


def verify(per: Perception, rows: np.ndarray, world: SimWorld, spec: GripperSpec, st: PerceptionSettings) -> None:
    """Rerun the kinematic approach and checks of candidates ``rows`` whose result is the screening mesh's
    (``per.exact`` False) on the perception's own mesh: their palm offsets, outcomes and checks are
    replaced in place, and they are marked exact."""
    if per.exact is None:
        return
    rows = np.asarray(rows, dtype=np.int64)
    rows = rows[~per.exact[rows]]
    if not len(rows):
        return
    t0 = time.perf_counter()
    x = per.candidates[rows]
    world.load_object(per.mesh.vertices, per.mesh.faces)
    try:
        res = close_kinematic(world, spec, x, float(np.linalg.norm(per.mesh.vertices, axis=1).max()))
    finally:
        world.clear_object()
    clear, keep = feasible(res, Grasps.from_array(x).moved(per.origin).array(), spec, per.plane, st)
    per.palm_offset[rows], per.outcome[rows] = res.palm_offset, res.outcome
    per.clear[rows], per.keep[rows] = clear, keep
    per.exact[rows] = True
    per.seconds["verify"] = per.seconds.get("verify", 0.0) + time.perf_counter() - t0


def score(per: Perception, model, task: str, space: GraspSpace, device: str | torch.device = "cpu") -> Perception:
    """Step 8: the TOG-CNN's ξ̂1–ξ̂3 and ζ̂ for ``task`` at every candidate, in one call (``per`` updated)."""
    t0 = time.perf_counter()
    xi, z = score_grasps(
        model,
        per.voxels,
        per.transform,
        per.candidates,
        space.d_scale,
        device,
        torch.tensor([catalog.TASK_INDEX[task]]),
    )
    per.xi, per.zeta = xi.astype(np.float64), z[:, 0].astype(np.float64)
    per.seconds["cnn"] = time.perf_counter() - t0
    if "total" in per.seconds:  # perception + scoring
        per.seconds["total"] += per.seconds["cnn"]
    return per
