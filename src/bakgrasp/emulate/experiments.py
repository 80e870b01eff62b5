"""The paper's two robot experiments on one perceived object-task pair.

**Top-10** (paper Table 3): the candidates left after the table filter with ζ̂ > 0.5 (if fewer than
``min_candidates`` pass, the ``min_candidates`` with the highest ζ̂), the 10 with the highest ξ̂2 among
those the robot's planner can plan on the perceived scene (``plan_filter``; the paper's table has no
No-plan entries: planning failures were not executed), executed in that order.

**BO** (paper Sec. 4.4): control x = (p, n, ψ, d), (p, n) one of those candidates, ψ and d continuous
within the candidates' [min, max] (the grasp space's ranges, :class:`bakgrasp.grasp.SearchBox`) — ψ ∈ [0, π/2]
(the training grid's rolls 0, π/4, π/2: φ, the CNN's scores, is informed only there) and d ∈ [0, 3 cm]
(the paper's hardware runs cut the standoff from 4 to 3 cm); objective = the
execution score; the first three trials are the plannable candidates with the highest ξ̂1, ξ̂2 and ξ̂3 (paper: "after filtering out planning
failures"; three distinct grasps: where one tops two scores the next best is taken); then BO up to ``trials`` with ``se`` (k_SE), ``phi`` (k_SE on φ =
the CNN's [ξ̂1, ξ̂2, ξ̂3] at x), ``bak`` (Bernoulli alternation of the two) and ``random``, over seeded
runs — on the batched engine of :mod:`bakgrasp.bo.engine` with a :class:`~bakgrasp.bo.domains.CandidateDomain`.
With ``plan_filter`` the robot's planner is a known constraint: a proposal it rejects (it sees only the
perceived scene) is moved to the nearest grasp it accepts before execution, and the GP is told the grasp
actually run — a departure from the paper, whose BO spent trials on No-plan proposals (``plan_filter:
false`` reproduces that).  A new (p, n, ψ, d) gets its palm pose from the kinematic approach on the reconstruction, like every
candidate.  Executions are memoised by the grasp *executed* (world pose and palm offset), not the one
requested: requested standoffs that the table stop moves to one height are one execution, and BO's "already
tried" check and the GP both see the executed standoff.
"""
from __future__ import annotations


import numpy as np
import torch

from ..bo.domains import CandidateDomain
from ..bo.engine import BatchedBO, Member
from ..grasp import Grasps, GraspSpace, SearchBox, encode
from ..schema import BOSettings, ExperimentSettings, Lengthscales
from ..bo.kernels import PhiAugment
from ..sim.gripper import GripperSpec
from ..sim.kinematic import close_kinematic
from ..sim.world import SimWorld
from .cell import Attempt, Cell
from ..planner.perception import Perception, PerceptionSettings, feasible, stop_at_table
from ..planner.ranking import first_choices, initial_choices


def grasp_key(x: np.ndarray) -> tuple:
    """Memo key of a grasp (p, n, ψ, d): the same grasp to 1e-6 is the same execution."""
    return tuple(np.round(x, 6).tolist())




def unit_lengthscales(scales: Lengthscales, box: SearchBox) -> tuple[float, ...]:
    """Per-dim unit-cube lengthscales of u = (p, n, ψ, d) from physical ones: ℓ_u = ℓ / (max − min) of that
    coordinate (p over the reconstruction's box, n over [−1, 1]) — one physical scale for every object, so
    a 2 cm scale along a pen and along a pan stays 2 cm."""
    b = box.bounds()
    phys = Grasps(point=np.full((1, 3), scales.point), normal=np.full((1, 3), scales.normal),
                  roll=np.array([scales.roll]), standoff=np.array([scales.standoff])).array()[0]
    return tuple((phys / (b[1] - b[0])).tolist())


class PairRunner:
    """Executes grasps of one perceived pair on the cell, memoised."""

    def __init__(self, cell: Cell, per: Perception, task: str, spec: GripperSpec, world: SimWorld, max_standoff: float,
                 checks: PerceptionSettings | None = None, reject_infeasible: bool = False):
        self.cell, self.per, self.task, self.spec, self.world = cell, per, task, spec, world
        self.max_standoff = float(max_standoff)  # the table stop grows d up to it
        self.checks = checks  # the candidates' checks on the reconstruction (table clearance, pad contact)
        self.reject = reject_infeasible and checks is not None  # run(): a new grasp failing them is not executed
        self.cache: dict[tuple, Attempt] = {}
        self.plans: dict[tuple, bool] = {}
        self.prepared: dict[tuple, tuple] = {}
        self.log: list[tuple[np.ndarray, float, Attempt]] = []
        self.radius = float(np.linalg.norm(per.mesh.vertices, axis=1).max())

    def close(self, x_local: np.ndarray):
        """(grasp, kinematic result) of one object-frame grasp approached and closed on the reconstruction,
        stopped above the table like the candidates (:func:`~.perception.stop_at_table`: its standoff may
        grow) when ``checks`` are given."""
        per = self.per
        self.world.load_object(per.mesh.vertices, per.mesh.faces)
        try:
            x = x_local[None].copy()
            res = close_kinematic(self.world, self.spec, x, self.radius)
            if self.checks is not None:
                x, res = stop_at_table(self.world, self.spec, x, res, per.origin, per.plane, self.checks,
                                       self.radius, self.max_standoff)
            return x[0], res
        finally:
            self.world.clear_object()

    def _prepare(self, x_local: np.ndarray, palm_offset: float | None) -> tuple[tuple, np.ndarray, float, bool]:
        """(execution key, world-frame grasp, palm offset, passes the candidates' checks) of one requested
        grasp, memoised: a new one (``palm_offset`` None) gets its palm pose from the kinematic approach on
        the reconstruction, which is also where the checks run (once per grasp, shared by planning and runs).
        The execution key is that of the grasp the robot would run — (world grasp, palm offset) to 1e-6 —
        so requests the table stop maps onto one grasp share one plan and one execution."""
        req = grasp_key(x_local) + (None if palm_offset is None else round(float(palm_offset), 6),)
        if req not in self.prepared:
            xw, res, ok = x_local.copy(), None, True
            if palm_offset is None:
                xw, res = self.close(x_local)  # the standoff may grow (stopped above the table)
                palm_offset = float(res.palm_offset[0])
            xw = Grasps.from_array(xw).moved(self.per.origin).array()[0]
            if res is not None and self.checks is not None:
                ok = bool(feasible(res, xw[None], self.spec, self.per.plane, self.checks)[1][0])
            self.prepared[req] = (grasp_key(np.r_[xw, palm_offset]), xw, float(palm_offset), ok)  # grasp, then s_f
        return self.prepared[req]

    def executed(self, x_local: np.ndarray, palm_offset: float | None = None) -> tuple[tuple, float]:
        """(execution key, executed standoff) of one requested object-frame grasp (:meth:`_prepare`)."""
        key, xw, _, _ = self._prepare(x_local, palm_offset)
        return key, float(Grasps.from_array(xw).standoff[0])

    def plannable(self, x_local: np.ndarray, palm_offset: float | None = None) -> bool:
        """Whether the robot would run the object-frame grasp: a new one (``palm_offset`` None) must pass
        the candidates' checks on the reconstruction (with ``checks``), and the planner must find a complete
        plan — all on the perceived scene and the robot model, never the hidden truth.  Memoised."""
        key, xw, s, ok = self._prepare(x_local, palm_offset)
        if key not in self.plans:
            self.plans[key] = ok and self.cell.plan(xw, s)[0] >= 1.0
        return self.plans[key]

    def candidate_plannable(self, i: int) -> bool:
        return self.plannable(self.per.candidates[i], self.per.palm_offset[i])

    def run(self, x_local: np.ndarray, palm_offset: float | None = None) -> Attempt:
        """Execute (memoised) one grasp; a new one (``palm_offset`` None) gets its palm pose from the
        reconstruction and, with ``reject_infeasible``, is rejected unexecuted (score 0, no plan) when it
        fails the candidates' checks — the robot does not run what its own planner flags."""
        key, xw, s, ok = self._prepare(x_local, palm_offset)
        if key not in self.cache:
            if self.reject and not ok:
                self.cache[key] = Attempt(0.0, 0.0, reason="rejected: fails the checks on the reconstruction")
            else:
                self.cache[key] = self.cell.execute(xw, s, self.task)
            self.log.append((xw, s, self.cache[key]))
        return self.cache[key]


def run_topk(runner: PairRunner, cand: np.ndarray, k: int, plan_filter: bool = True) -> list[float]:
    per = runner.per
    accept = runner.candidate_plannable if plan_filter else None
    return [runner.run(per.candidates[i], per.palm_offset[i]).score for i in first_choices(per.xi, cand, k, accept)]


def run_bo(runner: PairRunner, model, cand: np.ndarray, st: ExperimentSettings, bo: BOSettings, space: GraspSpace,
           pair_seed: int) -> tuple[dict[str, np.ndarray], dict[str, list[dict]]]:
    """({method: best score so far per trial [runs, trials]}, {method: per run its trace}) (module
    docstring); a trace lists per trial the kernel used ("init", "random", "se", "phi"), the candidate
    index of its (p, n), the object-frame grasp run (p, n, ψ, d; the executed standoff) and the score."""
    per = runner.per
    G = Grasps.from_array(per.candidates)
    box = SearchBox.of(per.mesh.bounds[0] - 1e-6, per.mesh.bounds[1] + 1e-6, space)
    upoints = box.surface_unit(G[cand])
    domain = CandidateDomain(torch.from_numpy(upoints), continuous=SearchBox.CONTINUOUS)
    bounds = torch.from_numpy(box.bounds())
    T = torch.from_numpy(per.transform).float()
    dev = next(model.parameters()).device
    with torch.no_grad():
        enc = model.encode(torch.from_numpy(per.voxels.astype(np.float32))[None, None].to(dev))

    def phi(x: torch.Tensor) -> torch.Tensor:
        """The CNN's [ξ̂1, ξ̂2, ξ̂3] at grasps x [..., 8] (domain units), differentiable in x."""
        shape = x.shape[:-1]
        feats = encode(x.reshape(1, -1, x.shape[-1]).float(), T.to(x.device), per.voxels.shape[0], space.d_scale)
        xi, _ = model.heads(model.grasp_code(enc, feats.to(dev)), torch.zeros(1, dtype=torch.long, device=dev))
        return xi.reshape(*shape, 3).to(x)

    transform = PhiAugment(phi, bounds, torch.zeros(3, dtype=torch.float64), torch.ones(3, dtype=torch.float64))
    members = [Member(m, r, pair_seed) for r in range(st.runs) for m in st.methods]
    firsts = initial_choices(per.xi, cand, st.n_init, runner.candidate_plannable if st.plan_filter else None)

    where = {int(i): k for k, i in enumerate(cand)}

    def to_unit(i: int) -> torch.Tensor:
        return torch.tensor([*upoints[where[i]], *box.continuous_unit(G[i])[0]], dtype=torch.float64)

    def decode(u: np.ndarray, k: int) -> tuple[np.ndarray, float | None]:
        """(object-frame grasp, palm offset or None: compute it) of domain point u on candidate cand[k]."""
        i = int(cand[k])
        g = box.with_continuous(G[i], u)
        same = np.isclose(g.roll[0], G.roll[i]) and np.isclose(g.standoff[0], G.standoff[i])
        return g.array()[0], (per.palm_offset[i] if same else None)

    u_cand = torch.stack([to_unit(int(i)) for i in cand]).numpy()
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij"), -1).reshape(-1, 2)

    seen: dict[int, set] = {}  # member row → grasps it has run

    def ok(b: int, u: np.ndarray, k: int) -> bool:
        x, s = decode(u, k)
        return runner.executed(x, s)[0] not in seen.get(b, ()) and runner.plannable(x, s)

    def as_executed(u: np.ndarray, k: int) -> np.ndarray:
        """u with its standoff coordinate moved to the standoff the robot runs (grown by the table stop;
        clipped to the range), so the GP is told the grasp executed."""
        x, s = decode(u, k)
        return box.set_standoff(u, runner.executed(x, s)[1])

    def repair(U: torch.Tensor) -> torch.Tensor:
        """A proposal the robot would not run (the planner rejects it, or a new grasp fails the candidates'
        checks on the reconstruction), or one this run has already tried, → the nearest (unit-cube
        distance) acceptable grasp among its own (p, n) with ψ, d on a 5 × 5 grid and the candidates as
        perceived; at most ``plan_checks`` checks, else the proposal stands (and scores what it scores)."""
        out = U.clone()
        idx = domain.index_of(U).numpy()
        for b, u in enumerate(U.numpy()):
            k = int(idx[b])
            if not ok(b, u, k):
                alts = np.concatenate([np.c_[np.repeat(u[None, :SearchBox.SURFACE], len(grid), 0), grid], u_cand])
                ks = np.r_[np.full(len(grid), k), np.arange(len(cand))]
                order = np.argsort(((alts - u) ** 2).sum(1), kind="stable")[:st.plan_checks]
                for j in order:
                    if ok(b, alts[j], int(ks[j])):
                        u, k = alts[j], int(ks[j])
                        break
            out[b] = torch.from_numpy(as_executed(u, k))
        return out

    initial_u = [to_unit(i) for i in firsts]

    ran: dict[int, list[tuple[int, list[float]]]] = {}  # member row → (candidate, grasp executed) per trial

    def objective(U: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(len(U), dtype=torch.float64)
        idx = domain.index_of(U).numpy()
        for b, u in enumerate(U.numpy()):
            x, s = decode(u, int(idx[b]))
            key, d = runner.executed(x, s)
            seen.setdefault(b, set()).add(key)
            run_grasp = Grasps.from_array(x).replace(standoff=d).array()[0]
            ran.setdefault(b, []).append((int(cand[idx[b]]), np.round(run_grasp, 5).tolist()))
            out[b] = runner.run(x, s).score
        return out

    scalar = st.lengthscale or bo.lengthscale
    ls = unit_lengthscales(st.lengthscales, box) if st.lengthscales else scalar
    settings = BOSettings.of(bo, trials=st.trials, n_init=st.n_init, lengthscale=ls,
                             phi_lengthscale=st.phi_lengthscale or scalar)
    res = BatchedBO(objective, domain, transform, members, settings,
                    initial=lambda b, t: initial_u[t], repair=repair if st.plan_filter else None).run()
    best = res.best_so_far().numpy()
    out: dict[str, np.ndarray] = {}
    traces: dict[str, list[dict]] = {}
    for m in st.methods:
        rows = [b for b, mem in enumerate(members) if mem.method == m]
        out[m] = best[rows]
        traces[m] = []
        for b in rows:
            traces[m].append({"kernel": [str(k) for k in res.kernel_used[b]],
                              "candidate": [c for c, _ in ran[b]], "grasp": [g for _, g in ran[b]],
                              "score": [float(y) for y in res.Y[b].numpy()]})
    return out, traces
