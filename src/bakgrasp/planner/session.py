"""Ask/tell BO-BAK on a robot: propose a grasp, execute it, tell its 0–4 score — persisted after every call.

    session = GraspSession.start(planner, "scene.ply", "pour", method="bak", seed=0, path="pour.json")
    g = session.ask()          # a Proposal: pose (input frame), point, normal, roll, standoff, scores
    session.tell(3)            # the person's score (0–4; fractions below 1 for a partial plan)
    GraspSession.load("pour.json", planner).ask()   # after a restart: the same next grasp

The paper's order (Sec. 4.4): the first ``n_init`` trials are the pool's top candidates by ξ̂1, ξ̂2, ξ̂3
(:func:`~.ranking.initial_choices`), then BO over x = (p, n, ψ, d) — (p, n) one of the pool's candidates,
ψ and d continuous within the grasp space's ranges (:class:`~bakgrasp.grasp.SearchBox`) — with the chosen
kernel (se | phi | sum | bak | random; φ = the CNN's ξ̂1–ξ̂3 at x) on :class:`~bakgrasp.bo.engine.BatchedBO`.
A grasp with a new ψ or d gets its palm pose from the kinematic approach on the stored mesh, stopped above
the table like the candidates (its standoff may grow: the GP is told the standoff executed).

``accept`` is the robot's own feasibility check: a callable taking a :class:`Candidate` (the grasp and its
4 × 4 pose in the input frame) → bool.  After the first trials, a proposal the robot rejects, that fails
the candidates' checks on the reconstruction, or that this run has tried already moves to the nearest
acceptable grasp (unit-cube distance) among its own (p, n) with ψ, d on a 5 × 5 grid and the pool's
candidates — at most ``repair_checks`` checks, else it stands (``repair=False``: proposals always stand,
the paper's protocol).  The first trials skip candidates the robot rejects.

One session can hold several members (runs × methods on the same scene, advanced together: the emulated
experiments); a robot's session has one (:meth:`ask` / :meth:`tell`).

State: one JSON file, written atomically after every ask and tell — the observation's digest, the model's,
the grasp space, the pool (candidates, palm offsets, scores), the object's mesh and voxels, every trial
(kernel, grasp, pose, score) and the engine's state (data, generator states, the GP's warm start, the
pending proposal).  Loading needs no perception: with the same planner a session continues identically.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import torch
import trimesh
from filelock import FileLock

from ..bo.domains import CandidateDomain
from ..bo.engine import BatchedBO, Member
from ..bo.kernels import METHODS, PhiAugment
from ..bo.prior import RankPrior
from ..errors import BadData, InputError, NoAcceptedGrasp, StaleInput
from ..grasp import Grasps, SearchBox, encode
from ..io import write_json
from ..schema import PRIOR_METHODS, BOSettings, SessionSettings
from ..sim.kinematic import close_kinematic
from ..sim.world import world as sim_world
from .observation import as_observation
from .perception import Perception, feasible, stop_at_table, verify
from .perception import score as score_candidates
from .planner import poses_in, require_checked
from .ranking import candidate_set, first_choices, initial_choices
from .session_file import check_document, read_document, seal, settings_of
from .session_file import pack as _pack

VERSION = 4  # still read: 3 (no `unaccepted`), 2 (phi_lengthscale 0 meant null: session_file.settings_of), 1
MAX_SCORE = 4.0
GRID = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij"), -1).reshape(-1, 2)


@dataclass(frozen=True)
class Candidate:
    """A grasp offered to the robot's check: ``grasp`` (a batch of one) and ``pose`` (4 × 4) in the input's
    frame; ``request`` the object-frame grasp asked for and ``request_palm`` its palm offset when it is a
    candidate's own (None: a new ψ or d, approached on the mesh)."""

    grasp: Grasps
    pose: np.ndarray
    request: np.ndarray
    request_palm: float | None


@dataclass(frozen=True)
class Proposal(Candidate):
    """The grasp to execute next (a :class:`Candidate`) with its ``trial`` (0-based), ``member``, the
    ``kernel`` that chose it, the CNN's ``xi`` (ξ̂1–ξ̂3 at the grasp) and ``zeta`` (ζ̂ of its candidate point),
    and ``candidate`` (its row in the pool); ``accepted`` the robot's check's verdict (None: no check; False
    only under ``session.unaccepted: keep``)."""

    trial: int = 0
    member: int = 0
    kernel: str = "init"
    xi: tuple[float, float, float] = (0.0, 0.0, 0.0)
    zeta: float = 0.0
    candidate: int = 0
    accepted: bool | None = None

    def record(self) -> dict[str, Any]:
        g = self.grasp.records()[0]
        return {
            "trial": self.trial,
            "member": self.member,
            "kernel": self.kernel,
            "pose": np.round(self.pose, 6).tolist(),
            "point": np.round(g["point"], 6).tolist(),
            "normal": np.round(g["normal"], 6).tolist(),
            "roll": round(g["roll"], 6),
            "standoff": round(g["standoff"], 6),
            "xi1": self.xi[0],
            "xi2": self.xi[1],
            "xi3": self.xi[2],
            "zeta": self.zeta,
            "candidate": self.candidate,
            "accepted": self.accepted,
        }


Accept = Optional[Callable[[Candidate], bool]]


def _key(x: np.ndarray) -> tuple:
    """The same grasp to 1e-6 is the same execution."""
    return tuple(np.round(x, 6).tolist())


class GraspSession:
    """Grasp trials on one object-task pair (module docstring).  Use :meth:`start`, :meth:`from_perception`
    or :meth:`load`."""

    def __init__(self, planner, path: Path | None, state: dict, accept: Accept, arrays: dict[str, np.ndarray]):
        self.planner, self.path, self.state, self.accept = planner, path, state, accept
        self._sealed = state.get("digest")  # the digest of the file as loaded (save checks it is still there)
        self._arrays = sc = arrays
        self.frame = np.asarray(state["frame"], dtype=np.float64)
        self.plane = None if state["scene"]["plane"] is None else np.asarray(state["scene"]["plane"])
        self.origin = np.asarray(state["scene"]["origin"], dtype=np.float64)
        self.pool_index = sc["pool"]
        self.pool = Grasps.from_array(sc["candidates"])
        self.palm, self.xi, self.zeta = sc["palm_offset"], sc["xi"], sc["zeta"]
        self.mesh = trimesh.Trimesh(sc["vertices"], sc["faces"], process=False)
        self.box = SearchBox.of(self.mesh.bounds[0] - 1e-6, self.mesh.bounds[1] + 1e-6, planner.space.robot())
        self.upoints = self.box.surface_unit(self.pool)
        self.session_settings = st = SessionSettings.model_validate(state["settings"])
        self.members = [Member(m, int(r), int(state["seed"])) for m, r in state["members"]]
        self.settings = session_bo(planner.bo, st, self.box)
        domain = CandidateDomain(torch.from_numpy(self.upoints), SearchBox.CONTINUOUS)
        transform = self._phi_transform()
        prior = self._prior(domain, transform) if any(m.method in PRIOR_METHODS for m in self.members) else None
        self.engine = BatchedBO(
            None,
            domain,
            transform,
            self.members,
            self.settings,
            initial=lambda b, t: self._unit(int(self.state["initial"][t])),
            prior=prior,
        )
        if state["engine"] is not None:
            self.engine.load_state_dict(state["engine"])
        self._prepared: dict[tuple, tuple] = {}

    # ------------------------------------------------------------------ creation and loading

    @classmethod
    def start(
        cls,
        planner,
        observation,
        task: str,
        method: str | None = None,
        seed: int = 0,
        path: str | Path | None = None,
        trials: int | None = None,
        accept: Accept = None,
    ) -> "GraspSession":
        """Perceive ``observation``, score it for ``task``, choose the first trials, save: a robot's session."""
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
        require_checked(per, str(obs.describe().get("path", "observation")))
        # a screened mesh: every candidate the session may propose is approached on the mesh itself
        verify(per, np.nonzero(per.clear)[0], sim_world(), planner.gripper, planner.perception)
        require_checked(per, str(obs.describe().get("path", "observation")))
        score_candidates(per, planner.model, task, planner.space, planner.device)
        return cls.from_perception(
            planner,
            per,
            F,
            task,
            obs.describe(),
            [st.method],
            1,
            seed,
            st,
            path,
            accept,
            perception_seconds=time.perf_counter() - t0,
        )

    @classmethod
    def from_perception(
        cls,
        planner,
        per: Perception,
        F: np.ndarray,
        task: str,
        observation: dict,
        methods: Sequence[str],
        runs: int,
        seed: int,
        settings: SessionSettings,
        path: str | Path | None = None,
        accept: Accept = None,
        repair: bool = True,
        perception_seconds: float | None = None,
    ) -> "GraspSession":
        """A session on a scored perception (``per`` object frame, ``F`` object → input frame): members
        ``runs`` × ``methods`` (run-major), seeded by ``seed``."""
        pool = candidate_set(per.keep, per.clear, per.zeta, planner.settings.min_candidates)
        if len(pool) == 0:
            raise InputError(f"{observation}: no candidate grasp passes the checks on the reconstruction")
        arrays = {
            "pool": pool,
            "candidates": per.candidates[pool],
            "palm_offset": per.palm_offset[pool],
            "xi": per.xi[pool],
            "zeta": per.zeta[pool],
            "voxels": per.voxels,
            "transform": per.transform,
            "vertices": np.asarray(per.mesh.vertices),
            "faces": np.asarray(per.mesh.faces),
        }
        state = {
            "version": VERSION,
            "task": task,
            "seed": int(seed),
            "members": [[m, r] for r in range(int(runs)) for m in methods],
            "repair": bool(repair),
            "model": {"source": planner.uri, "digest": planner.digest},
            "grasp_space": planner.space.to_dict(),
            "observation": observation,
            "settings": settings.to_dict(),
            "frame": np.asarray(F).tolist(),
            "perception_seconds": perception_seconds,
            "scene": {
                "origin": per.origin.tolist(),
                "plane": None if per.plane is None else per.plane.tolist(),
                **{k: _pack(v) for k, v in arrays.items()},
            },
            "initial": [],
            "trials": [],
            "rejected": [],
            "pending": None,
            "engine": None,
        }
        session = cls(planner, None if path is None else Path(path), state, accept, arrays)
        session._sealed = None if path is None else _digest_on_disk(Path(path))  # a new session replaces the file
        state["initial"] = initial_choices(
            session.xi, np.arange(len(pool)), settings.n_init, None if accept is None else session._accept_candidate
        )
        session.save()
        return session

    @classmethod
    def load(cls, path: str | Path, planner, accept: Accept = None) -> "GraspSession":
        """A saved session, checked against ``planner`` (the same model and grasp space)."""
        p = Path(path)
        state = read_document(p)
        if not isinstance(state, dict) or state.get("version") not in (1, 2, 3, VERSION):
            raise BadData(f"{p}: not a bakgrasp session file (version {VERSION})")
        arrays = check_document(p, state, planner)
        state["settings"] = settings_of(state["version"], state["settings"])
        if state["model"]["digest"] != planner.digest:
            raise StaleInput(
                f"{p}: the session was started with another model ({state['model']['source']}, "
                f"{state['model']['digest']}); this planner's is {planner.source} ({planner.digest})"
            )
        if state["grasp_space"] != planner.space.to_dict():
            raise StaleInput(f"{p}: the session's grasp grid differs from the model's")
        try:
            return cls(planner, p, state, accept, arrays)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError) as exc:  # parts the schema cannot judge
            raise BadData(f"{p}: the session's state does not load ({type(exc).__name__}: {str(exc)[:160]})") from None

    def save(self) -> None:
        """The state, sealed (:func:`~.session_file.seal`), written atomically under the file's lock; refused
        when another process changed the file since this session read or wrote it (no told score is lost)."""
        self.state["engine"] = self.engine.state_dict()
        self.state["version"] = VERSION
        self.state["digest"] = seal(self.state)
        if self.path is None:
            return
        with session_lock(self.path):
            on_disk = _digest_on_disk(self.path)
            if on_disk != self._sealed:
                raise StaleInput(
                    f"{self.path}: changed by another process since this session read it: reload "
                    "it (its last trial may already be told)"
                )
            write_json(self.path, self.state)
        self._sealed = self.state["digest"]

    # ------------------------------------------------------------------ ask / tell

    @property
    def trials(self) -> list[dict]:
        """Every told trial (all members), in order."""
        return self.state["trials"]

    @property
    def done(self) -> bool:
        return self.engine.done and self.state["pending"] is None

    def _single(self) -> None:
        if len(self.members) != 1:
            raise InputError(f"this session has {len(self.members)} members: use ask_batch / tell_batch")

    def ask(self) -> Proposal:
        """The next grasp to execute (the same one until it is told)."""
        self._single()
        return self.ask_batch()[0]

    def tell(self, score: float) -> None:
        """The execution score of the pending proposal: 0–4 (the paper's scale; below 1 a partial plan)."""
        self._single()
        self.tell_batch([score])

    def ask_batch(self) -> list[Proposal]:
        """Every member's next grasp."""
        if self.state["pending"] is not None:
            return [self._proposal(p) for p in self.state["pending"]]
        if self.engine.done:
            raise InputError(f"{self.path or 'session'}: all {self.settings.trials} trials are told")
        U, kinds = self.engine.ask()
        t = self.engine.t
        pending = []
        for b, u in enumerate(U.numpy()):
            moved = self.state["repair"] or self._was_rejected(b, u, self._index(u))
            if t >= self.settings.n_init and moved:
                u, k = self._repair(b, u, self._index(u))
                # the GP is told the standoff executed (grown where the table stops the approach)
                u = self.box.set_standoff(u, float(Grasps.from_array(self._prepare(u, k)[0]).standoff[0]))
            elif t < self.settings.n_init and (self.accept is not None or self._rejections(b)):
                u = self._initial_accepted(b, t, u)
            k = self._index(u)
            accepted = self._binds(b, t, u, k)
            request, palm = self._decode(u, k)
            x, s, _ = self._execution(request, palm)
            pending.append(
                {
                    "trial": t,
                    "member": b,
                    "kernel": kinds[b],
                    "u": u.tolist(),
                    "candidate": k,
                    "request": request.tolist(),
                    "request_palm": palm,
                    "grasp": x.tolist(),
                    "palm_offset": s,
                    "accepted": accepted,
                }
            )
        self.state["pending"] = pending
        self.save()
        return [self._proposal(p) for p in pending]

    def reject(self, reason: str = "", count_as: float | None = None) -> None:
        """The robot could not plan the pending proposal (one member).  By default it is not a trial: the
        next ask moves to the nearest grasp not rejected (a first trial: the next candidate by the same ξ̂;
        the paper's protocol skips these); ``count_as`` (e.g. 0, No plan) tells it as a trial instead."""
        self._single()
        pending = self.state["pending"]
        if pending is None:
            raise InputError(f"{self.path or 'session'}: reject without ask: ask for the grasp first")
        reason = str(reason)[:500]
        if count_as is not None:
            self.tell_batch([count_as], rejected=reason or "rejected")
            return
        p = pending[0]
        self.state.setdefault("rejected", []).append(
            {
                "trial": int(p["trial"]),
                "member": int(p["member"]),
                "executed": p["grasp"],
                "palm_offset": p["palm_offset"],
                "reason": reason,
            }
        )
        self.state["pending"] = None
        self.save()

    def tell_batch(self, scores: Sequence[float], rejected: str | None = None) -> None:
        """The execution scores of the pending proposals, one per member (``rejected``: the reason, for a
        proposal the robot could not plan told as a trial: :meth:`reject`)."""
        pending = self.state["pending"]
        if pending is None:
            raise InputError(f"{self.path or 'session'}: tell without ask: ask for the grasp to execute first")
        if len(scores) != len(pending):
            raise InputError(f"{len(scores)} scores for {len(pending)} pending grasps")
        ys = [parse_score(score) for score in scores]
        U = torch.tensor([p["u"] for p in pending], dtype=torch.float64)
        self.engine.tell(U, torch.tensor(ys, dtype=torch.float64))
        for p, y in zip(pending, ys):
            rec = self._proposal(p).record()
            rec.update(
                score=y,
                executed=p["grasp"],
                palm_offset=p["palm_offset"],
                request=p["request"],
                pool_candidate=int(self.pool_index[p["candidate"]]),
                **({} if rejected is None else {"rejected": rejected}),
            )
            self.state["trials"].append(rec)
        self.state["pending"] = None
        self.save()

    def member_trials(self, b: int = 0) -> list[dict]:
        return [t for t in self.trials if t["member"] == b]

    def summary(self) -> dict[str, Any]:
        mine = self.member_trials(0)
        scores = [t["score"] for t in mine]
        return {
            "task": self.state["task"],
            "method": self.members[0].method,
            "seed": self.state["seed"],
            "members": len(self.members),
            "observation": self.state["observation"],
            "model": self.state["model"],
            "trials_told": len(scores),
            "trials": self.settings.trials,
            "best": max(scores) if scores else None,
            "success": bool(scores) and max(scores) >= MAX_SCORE,
            "pending": self.state["pending"] is not None,
            "rejected": len(self._rejections(0)),  # proposals the robot could not plan, not trials
            "history": [{k: t[k] for k in ("trial", "kernel", "score", "candidate", "roll", "standoff")} for t in mine],
        }

    # ------------------------------------------------------------------ internals

    def _unit(self, i: int) -> torch.Tensor:
        return torch.tensor([*self.upoints[i], *self.box.continuous_unit(self.pool[i])[0]], dtype=torch.float64)

    def _index(self, u: np.ndarray) -> int:
        """The pool candidate whose (p, n) u sits on (the first of equal ones)."""
        return int(((self.upoints - u[: SearchBox.SURFACE]) ** 2).sum(1).argmin())

    def _prior(self, domain: CandidateDomain, transform: PhiAugment) -> RankPrior:
        """πBO's prior: the CNN's ζ̂ (of the grasp's candidate point) × ξ̂2 (at the grasp), ranked over every
        candidate × the ψ/d grid (:mod:`bakgrasp.bo.prior`)."""
        zeta = torch.from_numpy(np.asarray(self.zeta, dtype=np.float64))

        def score(u: torch.Tensor) -> torch.Tensor:
            return zeta[domain.index_of(u)].to(u) * transform.phi(transform.to_domain(u))[..., 1]

        return RankPrior(score, domain.grid(max(self.settings.acq_opt.grid, 2)), self.settings.prior.kappa)

    def _phi_transform(self) -> PhiAugment:
        model, dev = self.planner.model, self.planner.device
        vox = self._arrays["voxels"]
        T = torch.from_numpy(self._arrays["transform"]).float()
        with torch.no_grad():
            enc = model.encode(torch.from_numpy(vox.astype(np.float32))[None, None].to(dev))
        d_scale, task0 = self.planner.space.d_scale, torch.zeros(1, dtype=torch.long, device=dev)

        def phi(x: torch.Tensor) -> torch.Tensor:
            """The CNN's [ξ̂1, ξ̂2, ξ̂3] at grasps x [..., 8], differentiable in x."""
            shape = x.shape[:-1]
            feats = encode(x.reshape(1, -1, x.shape[-1]).float(), T.to(x.device), vox.shape[0], d_scale)
            xi, _ = model.heads(model.grasp_code(enc, feats.to(dev)), task0)
            return xi.reshape(*shape, 3).to(x)

        return PhiAugment(
            phi,
            torch.from_numpy(self.box.bounds()),
            torch.zeros(3, dtype=torch.float64),
            torch.ones(3, dtype=torch.float64),
        )

    def _decode(self, u: np.ndarray, k: int) -> tuple[np.ndarray, float | None]:
        """(object-frame grasp requested, its palm offset when it is pool candidate k's own, else None) of
        domain point u on candidate k."""
        g = self.box.with_continuous(self.pool[k], u)
        same = np.isclose(g.roll[0], self.pool.roll[k]) and np.isclose(g.standoff[0], self.pool.standoff[k])
        return g.array()[0], (float(self.palm[k]) if same else None)

    def _execution(self, request: np.ndarray, palm: float | None) -> tuple[np.ndarray, float, bool]:
        """(object-frame grasp executed, palm offset, passes the candidates' checks) of a request: a
        candidate's own as it is; a new one approached and closed on the mesh, stopped above the table."""
        req = _key(request) + (None if palm is None else round(palm, 6),)
        if req not in self._prepared:
            if palm is not None:
                self._prepared[req] = (np.array(request, dtype=np.float64), float(palm), True)
            else:
                self._prepared[req] = self._close(request[None])
        return self._prepared[req]

    def _prepare(self, u: np.ndarray, k: int) -> tuple[np.ndarray, float, bool]:
        return self._execution(*self._decode(u, k))

    def _close(self, x: np.ndarray) -> tuple[np.ndarray, float, bool]:
        w, spec, st = sim_world(), self.planner.gripper, self.planner.perception
        radius = float(np.linalg.norm(self.mesh.vertices, axis=1).max())
        w.load_object(self.mesh.vertices, self.mesh.faces)
        try:
            res = close_kinematic(w, spec, x, radius)
            if self.plane is not None:
                x, res = stop_at_table(
                    w, spec, x, res, self.origin, self.plane, st, radius, self.planner.space.max_standoff
                )
        finally:
            w.clear_object()
        ok = bool(feasible(res, Grasps.from_array(x).moved(self.origin).array(), spec, self.plane, st)[1][0])
        return x[0], float(res.palm_offset[0]), ok

    def _execution_key(self, x: np.ndarray, palm: float) -> tuple:
        """The grasp the robot runs — (world-frame grasp, palm offset) to 1e-6: requests the table stop maps
        onto one grasp are one execution."""
        return _key(np.r_[Grasps.from_array(x).moved(self.origin).array()[0], palm])

    def _input_frame(self, x: np.ndarray, palm: float) -> tuple[Grasps, np.ndarray]:
        g = Grasps.from_array(x)
        return g.transformed(self.frame), poses_in(self.frame, g, np.array([palm]))[0]

    def _candidate(self, request: np.ndarray, palm: float | None) -> Candidate:
        x, s, _ = self._execution(request, palm)
        g, pose = self._input_frame(x, s)
        return Candidate(g, pose, np.asarray(request, dtype=np.float64), palm)

    def _proposal(self, p: dict) -> Proposal:
        x = np.asarray(p["grasp"], dtype=np.float64)
        g, pose = self._input_frame(x, p["palm_offset"])
        with torch.no_grad():
            u = torch.tensor(p["u"], dtype=torch.float64)
            xi = self.engine.transform.phi(self.engine.transform.to_domain(u[None]))[0].tolist()
        k = int(p["candidate"])
        return Proposal(
            g,
            pose,
            np.asarray(p["request"], dtype=np.float64),
            p["request_palm"],
            int(p["trial"]),
            int(p["member"]),
            str(p["kernel"]),
            tuple(round(v, 6) for v in xi),
            round(float(self.zeta[k]), 6),
            k,
            p.get("accepted"),
        )

    def _acceptable(self, b: int, u: np.ndarray, k: int) -> bool:
        """Not tried by member b, passes the candidates' checks on the reconstruction and the robot's."""
        request, palm = self._decode(u, k)
        x, s, ok = self._execution(request, palm)
        if self._execution_key(x, s) in self._tried(b):
            return False
        return ok and (self.accept is None or bool(self.accept(self._candidate(request, palm))))

    def _tried(self, b: int) -> set:
        """Member b's executions: told trials and proposals the robot rejected (:meth:`reject`)."""
        done = [*self.member_trials(b), *self._rejections(b)]
        return {self._execution_key(np.asarray(t["executed"]), t["palm_offset"]) for t in done}

    def _rejections(self, b: int) -> list[dict]:
        return [r for r in self.state.get("rejected", []) if r["member"] == b]

    def _was_rejected(self, b: int, u: np.ndarray, k: int) -> bool:
        if not self._rejections(b):
            return False
        x, s, _ = self._prepare(u, k)
        keys = {self._execution_key(np.asarray(r["executed"]), r["palm_offset"]) for r in self._rejections(b)}
        return self._execution_key(x, s) in keys

    def _accept_candidate(self, i: int) -> bool:
        return bool(self.accept(self._candidate(self.pool[i].array()[0], float(self.palm[i]))))

    def _checks(self) -> int | None:
        """How many alternatives a rejected proposal may try (None: all, ``unaccepted: search``)."""
        st = self.session_settings
        return None if st.unaccepted == "search" else st.repair_checks

    def _repair(self, b: int, u: np.ndarray, k: int) -> tuple[np.ndarray, int]:
        """Member b's proposal (u on pool candidate k), or the nearest acceptable grasp among its own (p, n)
        with ψ, d on a 5 × 5 grid and the pool's candidates (at most :meth:`_checks` checks; else the
        proposal, which :meth:`_binds` then judges)."""
        if self._acceptable(b, u, k):
            return u, k
        u_pool = np.stack([self._unit(i).numpy() for i in range(len(self.pool))])
        alts = np.concatenate([np.c_[np.repeat(u[None, : SearchBox.SURFACE], len(GRID), 0), GRID], u_pool])
        ks = np.r_[np.full(len(GRID), k), np.arange(len(self.pool))]
        order = np.argsort(((alts - u) ** 2).sum(1), kind="stable")[: self._checks()]
        for j in order:
            if self._acceptable(b, alts[j], int(ks[j])):
                return alts[j], int(ks[j])
        return u, k

    def _initial_accepted(self, b: int, t: int, u: np.ndarray) -> np.ndarray:
        """A first trial's candidate, or — when the robot's check (maybe another than at the start) rejects
        it — the next by the same ξ̂ that it accepts and this member has not tried (the paper skips them;
        at most :meth:`_checks` checks; else the candidate, which :meth:`_binds` then judges)."""
        if self._acceptable(b, u, self._index(u)):
            return u
        ranked = first_choices(self.xi, np.arange(len(self.pool)), len(self.pool), None, t % 3)
        for i in ranked[: self._checks()]:
            if self._acceptable(b, self._unit(int(i)).numpy(), int(i)):
                return self._unit(int(i)).numpy()
        return u

    def _binds(self, b: int, t: int, u: np.ndarray, k: int) -> bool | None:
        """The robot's verdict on the grasp about to be proposed (None: no check).  A rejected one is never
        returned as accepted: under ``unaccepted: keep`` it is flagged False, else :class:`NoAcceptedGrasp`
        is raised and the session stays as it was (the engine's proposal is put back)."""
        if self._was_rejected(b, u, k):
            verdict = False
        elif self.accept is None:
            return None
        else:
            verdict = bool(self.accept(self._candidate(*self._decode(u, k))))
        if verdict:
            return True
        if self.session_settings.unaccepted == "keep":
            return False
        self.engine.load_state_dict(self.state["engine"])  # this ask did not happen
        checks = "every alternative" if self._checks() is None else f"{self._checks()} alternatives"
        raise NoAcceptedGrasp(
            f"{self.path or 'session'}: trial {t}, member {b}: the robot's check rejected the proposal and "
            f"{checks} nearest to it (session.repair_checks, session.unaccepted="
            f"{self.session_settings.unaccepted}): search further (unaccepted=search) or reject it"
        )


def session_model(path: str | Path) -> str:
    """The model a session file was started with (its file or MLflow URI), to load it again."""
    state = read_document(Path(path))
    try:
        return str(state["model"]["source"])
    except (KeyError, TypeError):
        raise BadData(f"{path}: not a bakgrasp session file (no model.source)") from None


_DECIMAL = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)")


def parse_score(score: Any) -> float:
    """A 0–4 execution score: a number, or a string in plain ASCII decimal (``3``, ``2.5``, ``-0``; no
    exponents, other digit scripts, ``nan`` or ``inf``)."""
    if isinstance(score, str):
        if not _DECIMAL.fullmatch(score.strip()):
            raise InputError(f"score={score!r}: a plain decimal number from 0 to {MAX_SCORE:g}")
        y = float(score.strip())
    elif isinstance(score, (int, float, np.integer, np.floating)) and not isinstance(score, bool):
        y = float(score)
    else:
        raise InputError(f"score={score!r}: a number from 0 to {MAX_SCORE:g}")
    if not np.isfinite(y) or not 0.0 <= y <= MAX_SCORE:
        raise InputError(f"score={score!r}: the paper's scale is 0 (no plan) … 4 (success)")
    return y + 0.0  # -0 → 0


def session_bo(bo: BOSettings, st: SessionSettings, box: SearchBox) -> BOSettings:
    """The engine settings of a session: ``conf/bo/``'s fit and acquisition, the session's trials and
    lengthscale priors (physical ``lengthscales`` turned into the unit cube's of this object's box)."""
    ls: float | tuple[float, ...] = st.lengthscale
    if st.lengthscales is not None:
        b = box.bounds()
        L = st.lengthscales
        phys = Grasps(
            point=np.full((1, 3), L.point),
            normal=np.full((1, 3), L.normal),
            roll=np.array([L.roll]),
            standoff=np.array([L.standoff]),
        ).array()[0]
        ls = tuple((phys / (b[1] - b[0])).tolist())
    return BOSettings.of(
        bo,
        trials=st.trials,
        n_init=st.n_init,
        lengthscale=ls,
        phi_lengthscale=st.lengthscale if st.phi_lengthscale is None else st.phi_lengthscale,
    )


def session_lock(path: Path, timeout: float = 120.0):
    """The inter-process lock of a session file (``FILE.lock`` beside it; re-entrant in one process): hold it
    across load → ask/tell → save so that two processes never act on one state."""
    return FileLock(f"{path}.lock", timeout=timeout, is_singleton=True)


def _digest_on_disk(path: Path) -> str | None:
    """The digest field of the session file now on disk (None: no file yet, or a file without one)."""
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "unreadable"
    return d.get("digest") if isinstance(d, dict) else "foreign"
