"""The warm planner service (``bakgrasp serve``): the model loaded once, HTTP + JSON, and an operator page.

    bakgrasp serve --model model.pt [--host 127.0.0.1] [--port 8765] [--root DIR]

FastAPI (its OpenAPI page at ``/docs``) on uvicorn, bound to 127.0.0.1 unless told otherwise.  Every path a
request names (meshes, depth images, session files) is relative to ``--root`` (default: the folder the
service starts in) and must stay inside it.  Sessions are the CLI's files, each call holding the file's
lock across load → act → save, so the service, the CLI and other processes can share one session.

Routes (POST bodies are JSON; errors are ``{"detail": one line}`` with 400 for a bad input, 404 for a
missing file, 409 for a session another process changed, 422 for a malformed request):

* ``GET /health`` — the model (file or URI, digest) and the root;
* ``POST /score`` — ``{mesh | cloud, task, top, units, by, format}``: the ranking (``format: ros`` gives
  PoseStamped fields, ``frame_id``, ``approach`` as the CLI's ``--format ros``);
* ``POST /plan`` — ``{depth, intrinsics, camera_pose, task, top, format}``: the same on a depth image;
* ``POST /session/new`` — ``{file, mesh | cloud | depth (+ intrinsics, camera_pose), task, method, seed,
  trials, units, force}``;
* ``POST /session/ask`` | ``/session/tell`` | ``/session/reject`` — ``{file}`` (+ ``score``; + ``reason``,
  ``count_as``), as ``bakgrasp session ask|tell|reject``;
* ``GET /session/show?file=`` — the summary; ``GET /session/scene?file=`` — what the page draws: the object
  mesh (input frame, at most 3,000 faces), the pending gripper pose and the tried grasps with their scores;
* ``GET /`` — the operator page (:data:`PAGE`): a session's object and proposed gripper in 3-D, the trial
  history, and buttons 0–4 that tell the score (the paper's human scoring loop).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any, Literal, Optional

import numpy as np
from fastapi import FastAPI, HTTPException, Query
from fastapi.responses import HTMLResponse
from filelock import Timeout
from pydantic import BaseModel, ConfigDict, Field

from ..errors import InputError, MissingInput, StaleInput
from .observation import observe
from .planner import Planner
from .session import GraspSession, parse_score, session_lock

MAX_PAGE_FACES = 3000  # the page's mesh is decimated to at most this many faces


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Observe(_Body):
    mesh: Optional[str] = None
    cloud: Optional[str] = None
    depth: Optional[str] = None
    intrinsics: Optional[str] = None
    camera_pose: Optional[str] = None
    units: str = "m"


class Rank(Observe):
    task: str
    top: int = Field(10, ge=1, le=1000)
    by: Optional[Literal["xi1", "xi2", "xi3", "zeta_xi2"]] = None  # None: planner.rank_by
    format: Literal["json", "ros"] = "json"
    frame_id: Optional[str] = None
    approach: float = Field(0.10, ge=0)


class NewSession(Observe):
    file: str
    task: str
    method: Literal["se", "phi", "sum", "bak", "random", "pibo", "bak_pibo"] = "bak"
    seed: int = 0
    trials: Optional[int] = Field(None, ge=1)
    force: bool = False


class SessionRef(_Body):
    file: str


class Tell(SessionRef):
    score: float | str


class Reject(SessionRef):
    reason: str = Field("", max_length=500)
    count_as: Optional[float | str] = None


class Service:
    """The planner and the root every path is relative to.  One request computes at a time (the physics
    world and the network are shared); the session files' own locks hold between processes."""

    def __init__(self, planner: Planner, root: Path):
        self.planner, self.root = planner, Path(root).resolve()
        self.busy = threading.Lock()

    def path(self, name: str | None, what: str = "file") -> Path | None:
        """``name`` under the root (None stays None); a path leaving the root is refused."""
        if name is None:
            return None
        p = (self.root / name).resolve()
        if not p.is_relative_to(self.root):
            raise InputError(f"{name}: the service reads and writes only under its root {self.root} ({what})")
        return p

    def observation(self, body: Observe):
        return observe(
            self.path(body.mesh, "mesh"),
            self.path(body.cloud, "cloud"),
            self.path(body.depth, "depth"),
            self.path(body.intrinsics, "intrinsics"),
            self.path(body.camera_pose, "camera pose"),
            body.units,
        )


def ranking_body(ranking, body: Rank, default_frame: str) -> dict[str, Any]:
    passed = int(ranking.perception.keep.sum())
    if body.format == "ros":
        frame = body.frame_id or default_frame
        return {"task": ranking.task, "frame_id": frame, "grasps": ranking.ros(frame, body.approach), "checked": passed}
    return {"task": ranking.task, "grasps": ranking.records(), "checked": passed, "seconds": ranking.seconds}


def scene(s: GraspSession) -> dict[str, Any]:
    """What the operator page draws for a session, in the input's frame: the mesh (decimated), the pending
    gripper pose (None when nothing is asked), every told trial's pose and score, the gripper's size."""
    mesh = s.mesh.copy()
    mesh.apply_transform(s.frame)
    if len(mesh.faces) > MAX_PAGE_FACES:
        pick = np.random.default_rng(0).choice(len(mesh.faces), MAX_PAGE_FACES, replace=False)
        mesh = mesh.submesh([np.sort(pick)], append=True)
    pending = s.state["pending"]
    g = s.planner.gripper
    scale = float(np.cbrt(np.linalg.det(s.frame[:3, :3])))
    return {
        "vertices": np.round(mesh.vertices, 6).tolist(),
        "faces": mesh.faces.tolist(),
        "pending": None if pending is None else s._proposal(pending[0]).record(),
        "trials": [{"trial": t["trial"], "pose": t["pose"], "score": t["score"]} for t in s.member_trials(0)],
        "gripper": {k: getattr(g, k) * scale for k in ("opening", "finger_length", "finger_width", "palm_width")},
        "summary": s.summary(),
    }


def create_app(planner: Planner, root: Path) -> FastAPI:
    """The service's FastAPI application (module docstring)."""
    svc = Service(planner, root)
    app = FastAPI(title="bakgrasp planner", description=__doc__.split("\n\n")[0])

    def guard(fn):
        try:
            with svc.busy:
                return fn()
        except Timeout as exc:
            raise HTTPException(409, f"{exc.lock_file}: locked by another process") from None
        except MissingInput as exc:
            raise HTTPException(404, str(exc)) from None
        except StaleInput as exc:
            raise HTTPException(409, str(exc)) from None
        except InputError as exc:
            raise HTTPException(400, str(exc)) from None

    @app.get("/health")
    def health() -> dict[str, Any]:
        return {"model": planner.uri, "digest": planner.digest, "root": str(svc.root)}

    @app.post("/score")
    def score(body: Rank) -> dict[str, Any]:
        def run():
            r = planner.rank(svc.observation(body), body.task, top=body.top, by=body.by)
            return ranking_body(r, body, "object")

        return guard(run)

    @app.post("/plan")
    def plan(body: Rank) -> dict[str, Any]:
        return guard(lambda: ranking_body(planner.rank(svc.observation(body), body.task, top=body.top), body, "world"))

    @app.post("/session/new")
    def session_new(body: NewSession) -> dict[str, Any]:
        def run():
            file = svc.path(body.file, "session")
            if file.exists() and not body.force:
                raise InputError(f"{body.file}: a session file is already there (force to replace it)")
            obs = svc.observation(body)
            with session_lock(file):
                s = GraspSession.start(planner, obs, body.task, body.method, body.seed, file, body.trials)
            return s.summary()

        return guard(run)

    def act(file: str, fn):
        def run():
            p = svc.path(file, "session")
            with session_lock(p):
                return fn(GraspSession.load(p, planner))

        return guard(run)

    @app.post("/session/ask")
    def session_ask(body: SessionRef) -> dict[str, Any]:
        return act(body.file, lambda s: s.ask().record())

    @app.post("/session/tell")
    def session_tell(body: Tell) -> dict[str, Any]:
        def tell(s: GraspSession):
            s.tell(parse_score(body.score))
            return s.summary()

        return act(body.file, tell)

    @app.post("/session/reject")
    def session_reject(body: Reject) -> dict[str, Any]:
        def reject(s: GraspSession):
            s.reject(body.reason, None if body.count_as is None else parse_score(body.count_as))
            return s.summary()

        return act(body.file, reject)

    @app.get("/session/show")
    def session_show(file: str = Query(...)) -> dict[str, Any]:
        return act(file, lambda s: s.summary())

    @app.get("/session/scene")
    def session_scene(file: str = Query(...)) -> dict[str, Any]:
        return act(file, scene)

    @app.get("/", response_class=HTMLResponse)
    def page() -> str:
        return PAGE

    return app


PAGE = (Path(__file__).with_name("operator.html")).read_text(encoding="utf-8")


def spawn(model: str | Path, root: str | Path, wait: float = 120.0) -> tuple[subprocess.Popen, str]:
    """A ``bakgrasp serve`` process on a free 127.0.0.1 port (tests, benchmarks), once it answers
    ``/health``: (the process, its base URL).  Terminate the process when done."""
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    cmd = [sys.executable, "-m", "bakgrasp.cli", "serve", "--model", str(model), "--port", str(port)]
    proc = subprocess.Popen([*cmd, "--root", str(root)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"bakgrasp serve exited ({proc.returncode}): {proc.stdout.read()[-2000:]}")
        try:
            with urllib.request.urlopen(url + "/health", timeout=1):
                return proc, url
        except OSError:
            time.sleep(0.2)
    proc.terminate()
    raise RuntimeError(f"bakgrasp serve did not answer on {url} within {wait:g} s")
