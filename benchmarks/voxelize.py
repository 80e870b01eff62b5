"""Speed of making one object: generation, preparation (repair/align/scale) and 50³ voxelisation.

    python benchmarks/voxelize.py [--per-category N]

Prints a line per stage and, last, one line of JSON. Goal (issue: foundation): voxelisation ≤ 0.2 s
per object on a 2-core laptop.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from bakgrasp import catalog
from bakgrasp.objects.generators import generate
from bakgrasp.objects.prepare import prepare
from bakgrasp.objects.sources import object_seed
from bakgrasp.objects.voxels import voxelize


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-category", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=50)
    a = ap.parse_args()
    t_gen, t_prep, t_vox, faces = [], [], [], []
    for cat in catalog.CATEGORY_NAMES:
        for i in range(a.per_category):
            rng = np.random.default_rng(object_seed(0, cat, i))
            t0 = time.perf_counter()
            g = generate(cat, rng)
            t1 = time.perf_counter()
            p = prepare(g.mesh, g.face_part, cat, rng)
            t2 = time.perf_counter()
            voxelize(p.mesh.vertices, p.mesh.faces, a.resolution)
            t3 = time.perf_counter()
            t_gen.append(t1 - t0)
            t_prep.append(t2 - t1)
            t_vox.append(t3 - t2)
            faces.append(len(p.mesh.faces))
    n = len(t_vox)
    print(f"objects            {n}")
    print(f"faces per object   mean {np.mean(faces):.0f}, max {np.max(faces)}")
    print(f"generate           {np.mean(t_gen) * 1e3:7.1f} ms/object")
    print(f"prepare            {np.mean(t_prep) * 1e3:7.1f} ms/object")
    print(f"voxelize {a.resolution}^3      {np.mean(t_vox) * 1e3:7.1f} ms/object (max {np.max(t_vox) * 1e3:.1f} ms)")
    print(
        json.dumps(
            {
                "objects": n,
                "voxel_seconds_per_object": float(np.mean(t_vox)),
                "voxel_seconds_max": float(np.max(t_vox)),
                "generate_seconds_per_object": float(np.mean(t_gen)),
                "prepare_seconds_per_object": float(np.mean(t_prep)),
                "summary": f"{n} objects: voxelisation {a.resolution}³ {np.mean(t_vox) * 1e3:.0f} ms per object "
                f"(max {np.max(t_vox) * 1e3:.0f} ms), generation {np.mean(t_gen) * 1e3:.0f} ms, "
                f"preparation {np.mean(t_prep) * 1e3:.0f} ms",
            }
        )
    )


if __name__ == "__main__":
    main()
