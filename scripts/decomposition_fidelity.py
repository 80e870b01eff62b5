"""How far each EOD object's contact shapes stand outside its mesh, by decomposition method (#31).

    python scripts/decomposition_fidelity.py [--draws 100] [--out reports/emulate_fidelity/decomposition.json]

For every EOD object, at the instance of each draw in ``--draws`` (the emulate stage's: ``eod.instance``
with the draw as its seed and the paper's variant): the convex decomposition by CoACD (the cell's
default) and by V-HACD at the old 50,000 voxels, measured by :func:`bakgrasp.emulate.decompose.excess`
(area-uniform samples of the pieces' surfaces; what lies outside the mesh).  The rule, stated with the
code before it was run: a decomposition is *on the mesh* when 90 % of its surface lies within 1 mm of it
(``outside_p90_m`` ≤ 0.001).  Descriptive of the contact geometry; it judges no grasp.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pybullet as pb
import trimesh

from bakgrasp.catalog import EOD
from bakgrasp.config import defaults
from bakgrasp.emulate.decompose import decompose, excess, read_hulls
from bakgrasp.emulate.eod import instance
from bakgrasp.io import write_json
from bakgrasp.pipeline.stage import provenance

RULE = "on the mesh: 90 % of the decomposition's surface within 1 mm of the mesh (outside_p90_m <= 0.001)"


def measure(pcid, exact: Path, mesh: trimesh.Trimesh, method: str, st) -> dict:
    out = exact.with_name(f"{exact.stem}-{method}.obj")
    t0 = time.perf_counter()
    decompose(*pcid, exact, out, method, st.coacd_threshold, 50000)
    seconds = time.perf_counter() - t0
    e = excess(mesh, read_hulls(out))
    return {**e, "on_mesh": e["outside_p90_m"] <= 1e-3, "seconds": round(seconds, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", default="100")
    ap.add_argument("--out", default="reports/emulate_fidelity/decomposition.json")
    a = ap.parse_args()
    cfg = defaults()
    st, draws = cfg.emulate.cell, [int(d) for d in a.draws.split(",")]
    cid = pb.connect(pb.DIRECT)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for draw in draws:
            for name in EOD:
                rec = instance(name, draw)
                mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
                exact = Path(tmp) / f"{name}-{draw}.obj"
                mesh.export(exact)
                row = {"object": name, "draw": draw, "faces": len(rec.faces)}
                row.update({m: measure((pb, cid), exact, mesh, m, st) for m in ("coacd", "vhacd")})
                rows.append(row)
                print(name, draw, {m: (row[m]["outside_p90_m"], row[m]["seconds"]) for m in ("coacd", "vhacd")})
    pb.disconnect(cid)
    summary = {
        m: {
            "on_mesh": sum(r[m]["on_mesh"] for r in rows),
            "of": len(rows),
            "outside_p90_mm_median": round(1000 * sorted(r[m]["outside_p90_m"] for r in rows)[len(rows) // 2], 3),
            "volume_ratio_max": max(r[m]["volume_ratio"] for r in rows),
            "seconds_max": max(r[m]["seconds"] for r in rows),
        }
        for m in ("coacd", "vhacd")
    }
    settings = {"coacd_threshold": st.coacd_threshold, "vhacd_resolution": 50000}
    out = {
        "what": __doc__.splitlines()[0],
        "rule": RULE,
        "settings": settings,
        "summary": summary,
        "objects": rows,
        "provenance": provenance(cfg, ("emulate.cell",), {"draws": draws}, "float64"),
    }
    write_json(Path(a.out), out)
    print(summary)


if __name__ == "__main__":
    main()
