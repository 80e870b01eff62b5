"""Crafted inputs are refused cheaply: peak memory and time of each ``bakgrasp`` command until it refuses.

    python benchmarks/untrusted_inputs.py

Each case is a file crafted the way a hostile or broken one was seen (a session holding a 1160³ voxel
array or 24 M vertices, ``trials = 1e9``, NaN vertices, out-of-range faces, a 2 M-face mesh, a model whose
config says ``hidden = 20000``), run as its own ``bakgrasp`` process; the process's peak resident memory
(``ru_maxrss`` of the child) and wall time are measured.  Goals: every case exits 2 (one line), with
peak memory ≤ 2 GB and ≤ 60 s.  Memory includes the interpreter, torch and the planner (~0.4 GB).
Last line: JSON.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
import torch
import trimesh

from bakgrasp.config import defaults
from bakgrasp.model import TOGCNN, save_model
from bakgrasp.planner import GraspSession, Planner
from bakgrasp.planner.session_file import pack, seal

ROOT = Path(__file__).resolve().parents[1]


def _bomb(shape: tuple[int, ...], dtype=np.uint8) -> dict:
    """A packed array of ``shape`` whose compressed bytes are tiny (all zeros), written without ever
    holding the array: the .npy header, then zeros streamed into the zip."""
    buf = io.BytesIO()
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": np.dtype(dtype).str, "fortran_order": False, "shape": shape})
    n = int(np.prod(shape)) * np.dtype(dtype).itemsize
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z, z.open("a.npy", "w", force_zip64=True) as f:
        f.write(header.getvalue())
        block = bytes(1 << 24)
        for i in range(0, n, len(block)):
            f.write(block[: min(len(block), n - i)])
    return {"npz": base64.b64encode(buf.getvalue()).decode("ascii")}


def _session(tmp: Path, model: Path) -> Path:
    mesh = trimesh.creation.box((0.06, 0.06, 0.12))
    mesh.export(tmp / "box.obj")
    path = tmp / "s.json"
    GraspSession.start(Planner.load(model), tmp / "box.obj", "pour", trials=5, path=path).ask()
    return path


def _cases(tmp: Path, model: Path) -> dict[str, list[str]]:
    base = json.loads(_session(tmp, model).read_text())

    def crafted(name: str, edit) -> list[str]:
        d = copy.deepcopy(base)
        edit(d)
        d["digest"] = seal(d)
        f = tmp / f"{name}.json"
        f.write_text(json.dumps(d))
        return ["session", "ask", str(f), "--model", str(model)]

    cases = {
        "voxels 1160^3": crafted("voxels", lambda d: d["scene"].__setitem__("voxels", _bomb((1160,) * 3, np.bool_))),
        "24 M vertices": crafted(
            "vertices", lambda d: d["scene"].__setitem__("vertices", _bomb((24_000_000, 3), np.float64))
        ),
        "trials 1e9": crafted("trials", lambda d: d["settings"].__setitem__("trials", 10**9)),
        "faces out of range": crafted(
            "faces", lambda d: d["scene"].__setitem__("faces", pack(np.array([[0, 1, 10**9]])))
        ),
        "no scene": crafted("noscene", lambda d: d.pop("scene")),
    }
    dense = trimesh.creation.icosphere(subdivisions=8, radius=0.05)  # 1.3 M faces
    dense.export(tmp / "dense.ply")
    cases["1.3 M-face mesh"] = ["score", str(tmp / "dense.ply"), "--task", "pour", "--model", str(model)]
    cfg = defaults().model
    torch.save(
        {"state_dict": TOGCNN(cfg).state_dict(), "config": {**cfg.to_dict(), "hidden": 20000}, "meta": {}},
        tmp / "wide.pt",
    )
    cases["hidden=20000 model"] = ["score", str(tmp / "box.obj"), "--task", "pour", "--model", str(tmp / "wide.pt")]
    return cases


def main() -> int:
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        model = tmp / "model.pt"
        save_model(model, TOGCNN(defaults().model), {"grasp": defaults().grasp.to_dict()})
        rows = {}
        for name, args in _cases(tmp, model).items():
            rows[name] = _run(args)
            r = rows[name]
            print(f"{name:<22} exit {r['exit']}  {r['peak_mb']:7.0f} MB  {r['seconds']:6.1f} s  {r['stderr'][:110]}")
    worst_mb = max(r["peak_mb"] for r in rows.values())
    worst_s = max(r["seconds"] for r in rows.values())
    ok = all(r["exit"] == 2 for r in rows.values()) and worst_mb <= 2048 and worst_s <= 60
    summary = (
        f"{len(rows)} crafted inputs: all refused with exit 2: {all(r['exit'] == 2 for r in rows.values())}; "
        f"peak {worst_mb:.0f} MB (goal ≤ 2048), slowest {worst_s:.1f} s (goal ≤ 60): goals {'met' if ok else 'NOT met'}"
    )
    print(summary)
    print(
        json.dumps(
            {"cases": rows, "peak_mb_max": worst_mb, "seconds_max": worst_s, "goals_met": ok, "summary": summary}
        )
    )
    return 0


def _run(args: list[str]) -> dict:
    """One command in a child process: its exit status, wall time and peak resident memory (MB)."""
    env = {**os.environ, "BAKGRASP_ROOT": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "bakgrasp.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    return {
        "exit": os.waitstatus_to_exitcode(status),
        "seconds": time.perf_counter() - t0,
        "peak_mb": usage.ru_maxrss / 1024.0,
        "stderr": err.strip().splitlines()[-1][:200] if err.strip() else "",
    }


if __name__ == "__main__":
    raise SystemExit(main())
