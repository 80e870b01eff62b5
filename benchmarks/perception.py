"""Perception speed on the EOD objects, and the mesher choice: height field vs open3d alpha shape / Poisson.

    python benchmarks/perception.py [--objects red_hammer mug ...] [--no-compare]

Per object: one noisy Kinect-like depth image of the object resting in the emulated cell, then the whole
perception pipeline (segmentation, height-field mesh, 50³ voxels, 4,500 candidates with the kinematic
approach and the table filter, TOG-CNN scores with an untrained network of the same size) timed by step.
The comparison meshes the same segmented cloud three ways and reports time, whether the result is
watertight, and its volume against the true object's.  The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from bakgrasp.catalog import EOD
from bakgrasp.config import defaults
from bakgrasp.emulate.cell import Cell
from bakgrasp.emulate.eod import EOD_INDEX, sample_physics
from bakgrasp.model import TOGCNN
from bakgrasp.objects.ingest import procedural_record
from bakgrasp.pinhole import backproject, camera_pose
from bakgrasp.pipeline.emulate import warm_up
from bakgrasp.planner.perception import PerceptionSettings, heightfield_mesh, perceive, segment
from bakgrasp.sim.camera import add_noise, render
from bakgrasp.sim.world import world


def compare_meshers(cloud: np.ndarray, plane: np.ndarray, st: PerceptionSettings, true_volume: float) -> dict:
    import open3d as o3d
    import trimesh

    out = {}
    t = time.perf_counter()
    hf, _ = heightfield_mesh(cloud, plane, st)
    out["heightfield"] = (time.perf_counter() - t, hf.is_watertight, hf.volume / true_volume)
    n = plane[:3]
    foot = cloud - (cloud @ n + plane[3])[:, None] * n + n * 1e-3
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.concatenate([cloud, foot]))).voxel_down_sample(0.003)
    t = time.perf_counter()
    m = o3d.geometry.TriangleMesh.create_from_point_cloud_alpha_shape(pc, 0.015)
    tm = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles))
    out["alpha_shape"] = (
        time.perf_counter() - t,
        tm.is_watertight,
        tm.volume / true_volume if tm.is_watertight else None,
    )
    obj = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    obj.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.01, max_nn=20))
    obj.orient_normals_towards_camera_location(np.array(defaults().emulate.camera.eye))
    fp = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(foot))
    fp.normals = o3d.utility.Vector3dVector(np.tile(-n, (len(foot), 1)))
    t = time.perf_counter()
    m, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson((obj + fp).voxel_down_sample(0.002), depth=6)
    tm = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles))
    out["poisson"] = (time.perf_counter() - t, tm.is_watertight, tm.volume / true_volume if tm.is_watertight else None)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", nargs="*", default=["red_hammer", "mug", "knife", "pen", "spatula", "black_pan"])
    ap.add_argument("--no-compare", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = defaults()
    spec, cam, st = cfg.gripper, cfg.emulate.camera, cfg.perception
    cell = Cell(spec, cfg.emulate.cell, "/tmp/bakgrasp-bench-meshes", cfg.grasp.max_standoff)
    model = TOGCNN(cfg.model).eval()
    warm_up(st)
    per_obj, mesh_cmp = {}, {}
    for k, name in enumerate(args.objects):
        o = EOD[name]
        rec = procedural_record(o.category, EOD_INDEX + list(EOD).index(name), seed=0)
        rng = np.random.default_rng(k)
        ph = sample_physics(o, rec.vertices, rec.faces, rec.face_part, rec.part_names, rng, (0.4, 0.8), 1.0, (0.3, 0.6))
        cell.load_object(name, o.category, rec.vertices, rec.faces, rec.face_part, rec.part_names, ph, rng)
        t = time.perf_counter()
        depth = add_noise(render(cell.p, cell.cid, cam), cam, rng)
        t_cam = time.perf_counter() - t
        per = perceive(depth, cam, st, spec, world(), seed=k, space=cfg.grasp, model=model, task=o.tasks[0])
        per_obj[name] = {"render_noise": t_cam, **per.seconds}
        print(f"{name:18s} render+noise {t_cam:5.2f} s  " + "  ".join(f"{s} {v:5.2f}" for s, v in per.seconds.items()))
        if not args.no_compare:
            cloud = backproject(depth, cam.intrinsics, camera_pose(cam.eye, cam.target))
            obj, plane = segment(cloud, st, k)
            cmp = compare_meshers(obj, plane, st, rec.volume)
            mesh_cmp[name] = cmp
            for m, (sec, wt, vol) in cmp.items():
                print(
                    f"    {m:12s} {sec:6.3f} s  watertight {str(wt):5s}  "
                    f"volume/true {vol if vol is None else round(vol, 2)}"
                )
    cell.close()
    total = [v["total"] for v in per_obj.values()]
    print(
        json.dumps(
            {
                "perception_s_per_object_mean": float(np.mean(total)),
                "perception_s_per_object_max": float(np.max(total)),
                "objects": len(total),
                "meshers": {n: {m: list(v) for m, v in c.items()} for n, c in mesh_cmp.items()},
                "summary": f"perception + scoring of {len(total)} EOD objects: {np.mean(total):.2f} s per object "
                f"(max {np.max(total):.2f} s)",
            }
        )
    )


if __name__ == "__main__":
    main()
