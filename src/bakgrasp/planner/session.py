"""Ask/tell BO-BAK on a robot: propose a grasp, execute it, tell its 0–4 score — persisted after every call.

    session = GraspSession.start(planner, "scene.ply", "pour", method="bak", seed=0, path="pour.json")
    g = session.ask()          # a Proposal: pose (input frame), point, normal, roll, standoff, scores
    session.tell(3)            # the person's score (0–4; fractions below 1 for a partial plan)
    GraspSession.load("pour.json", planner).ask()   # after a restart: the same next grasp

The paper's order (Sec. 4.4): the first ``n_init`` trials are the pool's top candidates by ξ̂1, ξ̂2, ξ̂3
(:func:`~.ranking.initial_choices`), then BO over x = (p, n, ψ, d) — (p, n) one of the pool's candidates,
ψ and d continuous within the grasp space's ranges (:class:`~bakgrasp.grasp.SearchBox`) — with the chosen
kernel (se | phi | sum | bak | random; φ = the CNN's ξ̂1–ξ̂3 at x) on :class:`~bakgrasp.bo.engine.BatchedBO`.
A grasp with a new ψ or d gets its palm pose from the kinematic approach on the stored mesh (stopped above
the table like the candidates).  ``accept`` (a robot's own feasibility check: a callable taking the
proposal's :class:`~bakgrasp.grasp.Grasps` of one in the input frame and its 4 × 4 pose) may reject a
proposal; it then moves to the nearest accepted grasp (unit-cube distance) among its own (p, n) with ψ, d on
a 5 × 5 grid and the pool's candidates, at most ``repair_checks`` checks; a grasp already tried moves the
same way.  The GP is told the grasp executed.

State: one JSON file, written atomically after every ask and tell — the observation's digest, the model's,
the grasp space, the pool (candidates, palm offsets, scores), the object's mesh and voxels, every trial
(kernel, grasp, pose, score) and the engine's state (data, generator states, the GP's warm start, the
pending proposal).  Loading it needs no perception: the same planner continues identically.
"""
from __future__ import annotations

import base64
import io
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import torch
import trimesh

from ..bo.domains import CandidateDomain
from ..bo.engine import BatchedBO, Member
from ..bo.kernels import METHODS, PhiAugment
from ..errors import BadData, InputError, StaleInput
from ..grasp import Grasps, SearchBox, encode
from ..io import read_json, write_json
from ..schema import BOSettings
from .observation import as_observation
from .perception import feasible, score as score_candidates, stop_at_table
from .ranking import candidate_set, initial_choices

VERSION = 1
MAX_SCORE = 4.0
Accept = Optional[Callable[[Grasps, np.ndarray], bool]]


@dataclass(frozen=True)
class Proposal:
    """The grasp to execute next: ``trial`` (0-based), the ``kernel`` that chose it, the grasp and its
    gripper ``pose`` in the input's frame, the CNN's ``xi`` (ξ̂1–ξ̂3) and ``zeta`` (ζ̂ of the candidate point),
    ``candidate`` (its row in the pool)."""
    trial: int
    kernel: str
    grasp: Grasps
    pose: np.ndarray
    xi: tuple[float, float, float]
    zeta: float
    candidate: int

    def record(self) -> dict[str, Any]:
        g = self.grasp.records()[0]
        return {"trial": self.trial, "kernel": self.kernel, "pose": np.round(self.pose, 6).tolist(),
                "point": np.round(g["point"], 6).tolist(), "normal": np.round(g["normal"], 6).tolist(),
                "roll": round(g["roll"], 6), "standoff": round(g["standoff"], 6),
                "xi1": self.xi[0], "xi2": self.xi[1], "xi3": self.xi[2], "zeta": self.zeta,
                "candidate": self.candidate}


def _pack(a: np.ndarray) -> dict:
    """An array as JSON: compressed .npy bytes in base64 (exact, any dtype)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, a=np.asarray(a))
    return {"npz": base64.b64encode(buf.getvalue()).decode("ascii")}


def _unpack(d: dict) -> np.ndarray:
    with np.load(io.BytesIO(base64.b64decode(d["npz"])), allow_pickle=False) as z:
        return z["a"]


class GraspSession:
    """One object-task pair on a robot (module docstring).  Use :meth:`start` and :meth:`load`."""

    def __init__(self, planner, path: Path | None, state: dict, accept: Accept = None):
        self.planner, self.path, self.state, self.accept = planner, path, state, accept
        self._arrays = {k: _unpack(v) for k, v in state["scene"].items() if isinstance(v, dict) and "npz" in v}
        sc = self._arrays
        self.frame = np.asarray(state["frame"], dtype=np.float64)
        self.plane = None if state["scene"]["plane"] is None else np.asarray(state["scene"]["plane"])
        self.origin = np.asarray(state["scene"]["origin"], dtype=np.float64)
        self.pool = Grasps.from_array(sc["candidates"])
        self.palm = sc["palm_offset"]
        self.xi, self.zeta = sc["xi"], sc["zeta"]
        self.mesh = trimesh.Trimesh(sc["vertices"], sc["faces"], process=False)
        self.box = SearchBox.of(self.mesh.bounds[0] - 1e-6, self.mesh.bounds[1] + 1e-6, planner.space.robot())
        self.upoints = self.box.surface_unit(self.pool)
        s = state["settings"]
        self.settings = BOSettings.of(planner.bo, trials=s["trials"], n_init=s["n_init"],
                                      lengthscale=s["lengthscale"], phi_lengthscale=s["phi_lengthscale"] or s["lengthscale"])
        self.members = [Member(state["method"], 0, int(state["seed"]))]
        self.engine = BatchedBO(None, CandidateDomain(torch.from_numpy(self.upoints), SearchBox.CONTINUOUS),
                                self._phi_transform(), self.members, self.settings,
                                initial=lambda b, t: self._unit(int(state["initial"][t])))
        if state["engine"] is not None:
            self.engine.load_state_dict(state["engine"])
        self._prepared: dict[tuple, tuple] = {}

    # ------------------------------------------------------------------ creation and loading

    @classmethod
    def start(cls, planner, observation, task: str, method: str | None = None, seed: int = 0,
              path: str | Path | None = None, trials: int | None = None, accept: Accept = None) -> "GraspSession":
        """Perceive ``observation``, score it for ``task``, choose the first trials and save the session."""
        if method is not None and method not in METHODS:
            raise InputError(f"method={method!r}: one of {', '.join(METHODS)}")
        planner.check_task(task)
        st = planner.settings.session
        st = st.replace(**{k: v for k, v in (("method", method), ("trials", trials)) if v is not None})
        if st.n_init > st.trials:
            raise InputError(f"trials={st.trials}: at least n_init={st.n_init} (the CNN's first choices)")
        obs = as_observation(observation)
        t0 = time.perf_counter()
        per, F = planner.perceive(obs, seed)
        score_candidates(per, planner.model, task, planner.space, planner.device)
        pool = candidate_set(per.keep, per.clear, per.zeta, planner.settings.min_candidates)
        if len(pool) == 0:
            raise InputError(f"{obs.describe()}: no candidate grasp passes the checks on the reconstruction")
        state = {
            "version": VERSION, "task": task, "method": st.method, "seed": int(seed),
            "model": {"source": str(planner.source), "digest": planner.digest},
            "grasp_space": planner.space.to_dict(), "observation": obs.describe(),
            "settings": st.to_dict(), "frame": F.tolist(), "perception_seconds": time.perf_counter() - t0,
            "scene": {"origin": per.origin.tolist(), "plane": None if per.plane is None else per.plane.tolist(),
                      "candidates": _pack(per.candidates[pool]), "palm_offset": _pack(per.palm_offset[pool]),
                      "xi": _pack(per.xi[pool]), "zeta": _pack(per.zeta[pool]), "pool": _pack(pool),
                      "voxels": _pack(per.voxels), "transform": _pack(per.transform),
                      "vertices": _pack(per.mesh.vertices), "faces": _pack(per.mesh.faces)},
            "initial": [], "trials": [], "pending": None, "engine": None,
        }
        session = cls(planner, None if path is None else Path(path), state, accept)
        xi = session.xi
        state["initial"] = initial_choices(xi, np.arange(len(xi)), st.n_init,
                                           None if accept is None else session._accept_candidate)
        session.save()
        return session

    @classmethod
    def load(cls, path: str | Path, planner, accept: Accept = None) -> "GraspSession":
        """A saved session, checked against ``planner`` (the same model and grasp space)."""
        p = Path(path)
        state = read_json(p)
        if not isinstance(state, dict) or state.get("version") != VERSION:
            raise BadData(f"{p}: not a bakgrasp session file (version {VERSION})")
        if state["model"]["digest"] != planner.digest:
            raise StaleInput(f"{p}: the session was started with another model ({state['model']['source']}, "
                             f"{state['model']['digest']}); this planner's is {planner.source} ({planner.digest})")
        if state["grasp_space"] != planner.space.to_dict():
            raise StaleInput(f"{p}: the session's grasp grid differs from the model's")
        return cls(planner, p, state, accept)

    def save(self) -> None:
        self.state["engine"] = self.engine.state_dict()
        if self.path is not None:
            write_json(self.path, self.state)

    # ------------------------------------------------------------------ ask / tell

    @property
    def trials(self) -> list[dict]:
        return self.state["trials"]

    @property
    def done(self) -> bool:
        return self.engine.done and self.state["pending"] is None

    def ask(self) -> Proposal:
        """The next grasp to execute (the same one until it is told)."""
        if self.state["pending"] is not None:
            return self._proposal(self.state["pending"])
        if self.engine.done:
            raise InputError(f"{self.path or 'session'}: all {self.settings.trials} trials are told")
        u, kinds = self.engine.ask()
        u = u[0].numpy()
        t = self.engine.t
        if t >= self.settings.n_init:
            u = self._repair(u)
        k = self._index(u)
        x, palm = self._prepare(u, k)
        pending = {"trial": t, "kernel": kinds[0], "u": u.tolist(), "candidate": k,
                   "grasp": x.tolist(), "palm_offset": palm}
        self.state["pending"] = pending
        self.save()
        return self._proposal(pending)

    def tell(self, score: float) -> None:
        """The execution score of the pending proposal: 0–4 (the paper's scale; below 1 a partial plan)."""
        pending = self.state["pending"]
        if pending is None:
            raise InputError(f"{self.path or 'session'}: tell without ask: ask for the grasp to execute first")
        try:
            y = float(score)
        except (TypeError, ValueError):
            raise InputError(f"score={score!r}: a number from 0 to {MAX_SCORE:g}") from None
        if not np.isfinite(y) or not 0.0 <= y <= MAX_SCORE:
            raise InputError(f"score={score!r}: the paper's scale is 0 (no plan) … 4 (success)")
        u = np.asarray(pending["u"], dtype=np.float64)
        u = self.box.set_standoff(u, float(Grasps.from_array(np.asarray(pending["grasp"])).standoff[0]))
        self.engine.tell(torch.from_numpy(u)[None], torch.tensor([y]))
        rec = self._proposal(pending).record()
        rec["score"] = y
        rec["object_grasp"] = pending["grasp"]
        self.state["trials"].append(rec)
        self.state["pending"] = None
        self.save()

    def summary(self) -> dict[str, Any]:
        scores = [t["score"] for t in self.trials]
        return {"task": self.state["task"], "method": self.state["method"], "seed": self.state["seed"],
                "observation": self.state["observation"], "model": self.state["model"],
                "trials_told": len(scores), "trials": self.settings.trials, "best": max(scores) if scores else None,
                "success": bool(scores) and max(scores) >= MAX_SCORE, "pending": self.state["pending"] is not None,
                "history": [{k: t[k] for k in ("trial", "kernel", "score", "candidate", "roll", "standoff")}
                            for t in self.trials]}

    # ------------------------------------------------------------------ internals

    def _unit(self, i: int) -> torch.Tensor:
        return torch.tensor([*self.upoints[i], *self.box.continuous_unit(self.pool[i])[0]], dtype=torch.float64)

    def _index(self, u: np.ndarray) -> int:
        return int(((self.upoints - u[:SearchBox.SURFACE]) ** 2).sum(1).argmin())

    def _phi_transform(self) -> PhiAugment:
        model, dev = self.planner.model, self.planner.device
        vox = self._arrays["voxels"]
        T = torch.from_numpy(self._arrays["transform"]).float()
        with torch.no_grad():
            enc = model.encode(torch.from_numpy(vox.astype(np.float32))[None, None].to(dev))
        d_scale, task0 = self.planner.space.d_scale, torch.zeros(1, dtype=torch.long, device=dev)

        def phi(x: torch.Tensor) -> torch.Tensor:
            shape = x.shape[:-1]
            feats = encode(x.reshape(1, -1, x.shape[-1]).float(), T.to(x.device), vox.shape[0], d_scale)
            xi, _ = model.heads(model.grasp_code(enc, feats.to(dev)), task0)
            return xi.reshape(*shape, 3).to(x)

        return PhiAugment(phi, torch.from_numpy(self.box.bounds()), torch.zeros(3, dtype=torch.float64),
                          torch.ones(3, dtype=torch.float64))

    def _prepare(self, u: np.ndarray, k: int) -> tuple[np.ndarray, float]:
        """(object-frame grasp as executed, palm offset) of domain point u on pool candidate k: the
        candidate's own palm offset when ψ and d are its own, else the approach on the stored mesh (the
        standoff may grow where the table stops it)."""
        key = (k, *np.round(u[SearchBox.SURFACE:], 9).tolist())
        if key not in self._prepared:
            g = self.box.with_continuous(self.pool[k], u)
            if np.isclose(g.roll[0], self.pool.roll[k]) and np.isclose(g.standoff[0], self.pool.standoff[k]):
                self._prepared[key] = (self.pool[k].array()[0], float(self.palm[k]), True)
            else:
                self._prepared[key] = self._close(g.array())
        x, palm, _ = self._prepared[key]
        return x, palm

    def _close(self, x: np.ndarray) -> tuple[np.ndarray, float, bool]:
        from ..sim.kinematic import close_kinematic
        from ..sim.world import world as sim_world

        w, spec, st = sim_world(), self.planner.gripper, self.planner.perception
        radius = float(np.linalg.norm(self.mesh.vertices, axis=1).max())
        w.load_object(self.mesh.vertices, self.mesh.faces)
        try:
            res = close_kinematic(w, spec, x, radius)
            if self.plane is not None:
                x, res = stop_at_table(w, spec, x, res, self.origin, self.plane, st, radius,
                                       self.planner.space.max_standoff)
        finally:
            w.clear_object()
        ok = bool(feasible(res, Grasps.from_array(x).moved(self.origin).array(), spec, self.plane, st)[1][0])
        return x[0], float(res.palm_offset[0]), ok

    def _input_frame(self, x: np.ndarray, palm: float) -> tuple[Grasps, np.ndarray]:
        from .planner import _poses

        g = Grasps.from_array(x)
        scale = float(np.cbrt(np.linalg.det(self.frame[:3, :3])))
        return g.transformed(self.frame), _poses(g, np.array([palm]), self.frame, scale)[0]

    def _proposal(self, pending: dict) -> Proposal:
        x = np.asarray(pending["grasp"], dtype=np.float64)
        g, pose = self._input_frame(x, pending["palm_offset"])
        with torch.no_grad():
            u = torch.tensor(pending["u"], dtype=torch.float64)
            u = torch.from_numpy(self.box.set_standoff(u.numpy(), float(Grasps.from_array(x).standoff[0])))
            xi = self.engine.transform.phi(self.engine.transform.to_domain(u[None]))[0].tolist()
        k = int(pending["candidate"])
        return Proposal(int(pending["trial"]), str(pending["kernel"]), g, pose, tuple(round(v, 6) for v in xi),
                        round(float(self.zeta[k]), 6), k)

    def _tried(self) -> set:
        return {tuple(np.round(t["object_grasp"], 6).tolist()) for t in self.trials}

    def _acceptable(self, u: np.ndarray, k: int, tried: set) -> bool:
        x, palm = self._prepare(u, k)
        if tuple(np.round(x, 6).tolist()) in tried:
            return False
        key = (k, *np.round(u[SearchBox.SURFACE:], 9).tolist())
        if not self._prepared[key][2]:  # fails the candidates' checks on the reconstruction
            return False
        if self.accept is None:
            return True
        g, pose = self._input_frame(x, palm)
        return bool(self.accept(g, pose))

    def _accept_candidate(self, i: int) -> bool:
        g, pose = self._input_frame(self.pool[i].array()[0], float(self.palm[i]))
        return bool(self.accept(g, pose))

    def _repair(self, u: np.ndarray) -> np.ndarray:
        """A proposal the robot would not run, or one already tried → the nearest acceptable grasp among its
        own (p, n) with ψ, d on a 5 × 5 grid and the pool's candidates (at most ``repair_checks`` checks;
        else the proposal stands)."""
        tried = self._tried()
        k = self._index(u)
        if self._acceptable(u, k, tried):
            return u
        grid = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij"), -1).reshape(-1, 2)
        u_pool = np.stack([self._unit(i).numpy() for i in range(len(self.pool))])
        alts = np.concatenate([np.c_[np.repeat(u[None, :SearchBox.SURFACE], len(grid), 0), grid], u_pool])
        ks = np.r_[np.full(len(grid), k), np.arange(len(self.pool))]
        order = np.argsort(((alts - u) ** 2).sum(1), kind="stable")[:self.state["settings"]["repair_checks"]]
        for j in order:
            if self._acceptable(alts[j], int(ks[j]), tried):
                return alts[j]
        return u


