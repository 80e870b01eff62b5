"""The true object's contact shapes: a convex decomposition that stays on the mesh (#31).

A dynamic body in Bullet collides through convex pieces, so the cell gives every true object a convex
decomposition of its mesh.  Its surface is the object the gripper touches: where it stands proud of the
mesh, the pads stop on a phantom surface, the palm meets it early and contact normals come from facets
that are not there.  Two methods (``emulate.cell.decomposition``):

* ``coacd`` (default) — CoACD (Wei et al., SIGGRAPH 2022), collision-aware: it cuts the mesh itself into
  pieces whose concavity is at most ``coacd_threshold``, so the pieces' hulls hug the surface.
* ``vhacd`` — PyBullet's V-HACD at ``vhacd_resolution`` voxels: hulls of a voxelisation, proud of the
  mesh by about a voxel (the cell's decomposition before #31).

:func:`excess` measures what matters: how far the decomposition's surface lies *outside* the mesh (its
inside faces, where pieces meet, are not a surface anything touches).  ``reports/emulate_fidelity/
decomposition.json`` (``python scripts/decomposition_fidelity.py``) has it for every EOD object.

CoACD runs in a child process (``python -m bakgrasp.emulate.decompose``): its C++ core aborts the process
on some inputs, and a decomposition failure must be a one-line error naming the mesh, not a dead stage.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import trimesh

from ..io import atomic_open, atomic_path, quiet_stdout

METHODS = ("coacd", "vhacd")
TIMEOUT_S = 900  # one object's CoACD run; the largest EOD mesh takes ~15 s here


def write_hulls(path: Path, hulls: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """An OBJ with one ``o`` block per convex piece (the layout PyBullet reads as a compound of hulls)."""
    with atomic_open(path) as f:
        base = 1
        for k, (v, fc) in enumerate(hulls):
            f.write(f"o hull_{k}\n")
            f.writelines(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in v)
            f.writelines(f"f {a + base} {b + base} {c + base}\n" for a, b, c in fc)
            base += len(v)


def read_hulls(path: Path) -> list[trimesh.Trimesh]:
    """The convex pieces of an OBJ written by :func:`write_hulls` or by V-HACD."""
    pieces, verts, faces = [], [], []
    offset = 0

    def close() -> None:
        if faces:
            f = np.array(faces, dtype=np.int64) - 1 - offset
            pieces.append(trimesh.Trimesh(np.array(verts[offset:]), f, process=False))

    for line in Path(path).read_text().splitlines():
        tag, _, rest = line.partition(" ")
        if tag == "o":
            close()
            offset, faces = len(verts), []
        elif tag == "v":
            verts.append([float(x) for x in rest.split()[:3]])
        elif tag == "f":
            faces.append([int(x.split("/")[0]) for x in rest.split()[:3]])
    close()
    return pieces


def coacd_hulls(vertices: np.ndarray, faces: np.ndarray, threshold: float, seed: int = 0):
    """CoACD's convex pieces [(vertices, faces)] of a closed mesh (in this process)."""
    import coacd  # lazy: only the child process of :func:`decompose` needs it

    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    # preprocess "off": the EOD meshes are closed already, and CoACD's manifold preprocessing aborts on some
    return [
        (np.asarray(v), np.asarray(f))
        for v, f in coacd.run_coacd(mesh, threshold=threshold, seed=seed, preprocess_mode="off")
    ]


def decompose(p, cid: int, exact: Path, out: Path, method: str, threshold: float, resolution: int) -> None:
    """Write the convex decomposition of the mesh ``exact`` (OBJ) to ``out`` atomically; ``p``/``cid``: a
    PyBullet client (V-HACD).  Raises RuntimeError naming the mesh when the method fails."""
    with atomic_path(out) as tmp:  # unique per process: concurrent runs may share the cache
        if method == "coacd":
            cmd = [
                sys.executable,
                "-m",
                "bakgrasp.emulate.decompose",
                str(exact),
                str(tmp),
                "--threshold",
                str(threshold),
            ]
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
            if r.returncode != 0:
                why = (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
                raise RuntimeError(f"CoACD failed on {exact}: {why}")
        elif method == "vhacd":
            with quiet_stdout():  # V-HACD prints its usage and progress on the C stdout
                p.vhacd(str(exact), str(tmp), str(tmp) + ".log", resolution=resolution, physicsClientId=cid)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(str(tmp) + ".log")
        else:
            raise ValueError(f"emulate.cell.decomposition={method!r}: expected one of {', '.join(METHODS)}")
        pieces = read_hulls(tmp) if tmp.exists() else []
        if not pieces or any(len(q.faces) < 4 for q in pieces):
            raise RuntimeError(f"{method} produced no usable decomposition for {exact}")


def excess(mesh: trimesh.Trimesh, pieces: list[trimesh.Trimesh], n: int = 20000, seed: int = 0) -> dict:
    """How far the decomposition's surface stands outside ``mesh``: over ``n`` area-uniform samples of the
    pieces' surfaces, the share more than 0.5 mm and 1 mm outside, the 90th percentile and the largest
    excess (m; samples inside the mesh count 0), and the pieces' volume over the mesh's."""
    hull = trimesh.util.concatenate(pieces)
    pts, _ = trimesh.sample.sample_surface(hull, n, seed=seed)
    out = np.clip(-trimesh.proximity.signed_distance(mesh, pts), 0.0, None)  # trimesh: + inside
    return {
        "pieces": len(pieces),
        "volume_ratio": round(float(sum(abs(q.volume) for q in pieces) / abs(mesh.volume)), 4),
        "outside_over_0.5mm": round(float((out > 5e-4).mean()), 4),
        "outside_over_1mm": round(float((out > 1e-3).mean()), 4),
        "outside_p90_m": round(float(np.percentile(out, 90)), 6),
        "outside_max_m": round(float(out.max()), 6),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description="CoACD convex decomposition of one OBJ mesh (the cell's child process)")
    ap.add_argument("mesh")
    ap.add_argument("out")
    ap.add_argument("--threshold", type=float, required=True)
    a = ap.parse_args()
    m = trimesh.load(a.mesh, process=False, force="mesh")
    if len(m.faces) < 4 or not m.is_watertight:
        print(f"{a.mesh}: not a closed triangle mesh ({len(m.faces)} faces)", file=sys.stderr)
        return 2
    write_hulls(Path(a.out), coacd_hulls(m.vertices, m.faces, a.threshold))
    return 0


if __name__ == "__main__":
    sys.exit(main())
