"""The paper's two robot experiments on one perceived object-task pair.

**Top-10** (paper Table 3): the candidates left after the table filter with ζ̂ > 0.5 (if fewer than
``min_candidates`` pass, the ``min_candidates`` with the highest ζ̂), the 10 with the highest ξ̂2 among
those the robot's planner can plan on the perceived scene (``plan_filter``; the paper's table has no
No-plan entries: planning failures were not executed), executed in that order.

**BO** (paper Sec. 4.4): control x = (p, n, ψ, d), (p, n) one of those candidates, ψ and d continuous
within the candidates' [min, max] — ψ ∈ [0, π/2] (the training grid's rolls 0, π/4, π/2: φ, the CNN's
scores, is informed only there; ``roll_range`` up to [0, π) covers every distinct roll of a parallel
gripper) and d ∈ [0, 3 cm] (the paper's hardware runs cut the standoff from 4 to 3 cm); objective = the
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
from ..schema import BOSettings, ExperimentSettings, Lengthscales
from ..bo.kernels import PhiAugment
from ..sim.gripper import GripperSpec
from ..sim.kinematic import close_kinematic
from ..sim.world import SimWorld
from .cell import Attempt, Cell
from .perception import Perception, PerceptionSettings, feasible, grasp_features_torch, stop_at_table


def grasp_key(x: np.ndarray) -> tuple:
    """Memo key of a grasp (p, n, ψ, d): the same grasp to 1e-6 is the same execution."""
    return tuple(np.round(x, 6).tolist())




def unit_lengthscales(scales: Lengthscales, lo: np.ndarray, hi: np.ndarray, roll_range, standoff_range
                      ) -> tuple[float, ...]:
    """Per-dim unit-cube lengthscales of u = (p, n, ψ, d) from physical ones: ℓ_u = ℓ / (max − min) of that
    coordinate (p over the reconstruction's box, n over [−1, 1]) — one physical scale for every object, so
    a 2 cm scale along a pen and along a pan stays 2 cm."""
    span = np.r_[np.asarray(hi, float) - np.asarray(lo, float), [2.0] * 3,
                 roll_range[1] - roll_range[0], standoff_range[1] - standoff_range[0]]
    phys = np.r_[[scales.point] * 3, [scales.normal] * 3, scales.roll,
                 scales.standoff]
    return tuple((phys / span).tolist())


def candidate_set(per: Perception, min_candidates: int) -> np.ndarray:
    """Indices of the candidates BO and top-10 may use: kept, ζ̂ > 0.5 (or the best ``min_candidates``).
    When no candidate passes the grasp check, those clear of the table are used."""
    kept = np.nonzero(per.keep)[0]
    if len(kept) == 0:
        kept = np.nonzero(per.clear)[0]
    if len(kept) == 0:
        return kept
    good = kept[per.zeta[kept] > 0.5]
    if len(good) >= min(min_candidates, len(kept)):
        return good
    return kept[np.argsort(-per.zeta[kept], kind="stable")[:min_candidates]]


def top_k(per: Perception, cand: np.ndarray, k: int, score: int = 1, keep=None) -> np.ndarray:
    """The ``k`` candidates of ``cand`` with the highest ξ̂_{score+1} (ties by index) for which ``keep(i)``
    holds (all when None); ``keep`` is called in rank order only until ``k`` are found."""
    order = cand[np.argsort(-per.xi[cand, score], kind="stable")]
    if keep is None:
        return order[:k]
    out = []
    for i in order:
        if len(out) == k:
            break
        if keep(int(i)):
            out.append(int(i))
    return np.asarray(out, dtype=np.int64)


class PairRunner:
    """Executes grasps of one perceived pair on the cell, memoised."""

    def __init__(self, cell: Cell, per: Perception, task: str, spec: GripperSpec, world: SimWorld,
                 checks: PerceptionSettings | None = None, reject_infeasible: bool = False):
        self.cell, self.per, self.task, self.spec, self.world = cell, per, task, spec, world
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
                                       self.radius)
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
            xw[0:3] += self.per.origin
            if res is not None and self.checks is not None:
                ok = bool(feasible(res, xw[None], self.spec, self.per.plane, self.checks)[1][0])
            self.prepared[req] = (grasp_key(np.r_[xw, palm_offset]), xw, float(palm_offset), ok)
        return self.prepared[req]

    def executed(self, x_local: np.ndarray, palm_offset: float | None = None) -> tuple[tuple, float]:
        """(execution key, executed standoff) of one requested object-frame grasp (:meth:`_prepare`)."""
        key, xw, _, _ = self._prepare(x_local, palm_offset)
        return key, float(xw[7])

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


def first_choices(runner: PairRunner, cand: np.ndarray, k: int, plan_filter: bool, score: int = 1) -> np.ndarray:
    """The top ``k`` candidates by ξ̂_{score+1}, plannable ones only when ``plan_filter``; when fewer than
    ``k`` can be planned the best unplannable ones fill the list (they score No plan)."""
    per = runner.per
    if not plan_filter:
        return top_k(per, cand, k, score)
    good = top_k(per, cand, k, score, runner.candidate_plannable)
    if len(good) < k:
        rest = [i for i in top_k(per, cand, len(cand), score) if i not in set(good.tolist())]
        good = np.concatenate([good, np.asarray(rest[:k - len(good)], dtype=np.int64)])
    return good


def initial_choices(runner: PairRunner, cand: np.ndarray, n: int, plan_filter: bool) -> list[int]:
    """BO's first ``n`` trials: the top candidate by ξ̂1, ξ̂2, ξ̂3 (cycling), each distinct from the earlier
    picks — where one grasp tops two of the scores, the next-best of the later score is taken (a repeated
    trial tells the GP nothing).  Repeats only when ``cand`` has fewer than ``n`` candidates."""
    out: list[int] = []
    for j in range(n):
        ranked = first_choices(runner, cand, min(len(cand), n), plan_filter, j % 3)
        out.append(next((int(i) for i in ranked if int(i) not in out), int(ranked[0])))
    return out


def run_topk(runner: PairRunner, cand: np.ndarray, k: int, plan_filter: bool = True) -> list[float]:
    per = runner.per
    return [runner.run(per.candidates[i], per.palm_offset[i]).score
            for i in first_choices(runner, cand, k, plan_filter)]


def run_bo(runner: PairRunner, model, cand: np.ndarray, st: ExperimentSettings, bo: BOSettings, d_scale: float,
           pair_seed: int) -> tuple[dict[str, np.ndarray], dict[str, list[dict]]]:
    """({method: best score so far per trial [runs, trials]}, {method: per run its trace}) (module
    docstring); a trace lists per trial the kernel used ("init", "random", "se", "phi"), the candidate
    index of its (p, n), the object-frame grasp run (p, n, ψ, d; the executed standoff) and the score."""
    per = runner.per
    pts = per.candidates[cand]
    lo = per.mesh.bounds[0] - 1e-6
    hi = per.mesh.bounds[1] + 1e-6
    upoints = np.concatenate([(pts[:, 0:3] - lo) / (hi - lo), (pts[:, 3:6] + 1) / 2], axis=1).clip(0, 1)
    domain = CandidateDomain(torch.from_numpy(upoints), continuous=2)
    bounds = torch.tensor([[*lo, -1, -1, -1, st.roll_range[0], st.standoff_range[0]],
                           [*hi, 1, 1, 1, st.roll_range[1], st.standoff_range[1]]], dtype=torch.float64)
    T = torch.from_numpy(per.transform).float()
    dev = next(model.parameters()).device
    with torch.no_grad():
        enc = model.encode(torch.from_numpy(per.voxels.astype(np.float32))[None, None].to(dev))

    def phi(x: torch.Tensor) -> torch.Tensor:
        """The CNN's [ξ̂1, ξ̂2, ξ̂3] at grasps x [..., 8] (domain units), differentiable in x."""
        shape = x.shape[:-1]
        feats = grasp_features_torch(x.reshape(1, -1, 8).float(), T.to(x.device), per.voxels.shape[0], d_scale)
        xi, _ = model.heads(model.grasp_code(enc, feats.to(dev)), torch.zeros(1, dtype=torch.long, device=dev))
        return xi.reshape(*shape, 3).to(x)

    transform = PhiAugment(phi, bounds, torch.zeros(3, dtype=torch.float64), torch.ones(3, dtype=torch.float64))
    members = [Member(m, r, pair_seed) for r in range(st.runs) for m in st.methods]
    firsts = initial_choices(runner, cand, st.n_init, st.plan_filter)

    where = {int(i): k for k, i in enumerate(cand)}

    def encode(i: int) -> torch.Tensor:
        x = per.candidates[i]
        u_c = [(x[6] - st.roll_range[0]) / (st.roll_range[1] - st.roll_range[0]),
               (x[7] - st.standoff_range[0]) / (st.standoff_range[1] - st.standoff_range[0])]
        return torch.tensor([*upoints[where[i]], *np.clip(u_c, 0, 1)], dtype=torch.float64)

    def decode(u: np.ndarray, k: int) -> tuple[np.ndarray, float | None]:
        """(object-frame grasp, palm offset or None: compute it) of domain point u on candidate cand[k]."""
        i = int(cand[k])
        x = per.candidates[i].copy()
        x[6] = st.roll_range[0] + u[6] * (st.roll_range[1] - st.roll_range[0])
        x[7] = st.standoff_range[0] + u[7] * (st.standoff_range[1] - st.standoff_range[0])
        same = np.isclose(x[6], per.candidates[i, 6]) and np.isclose(x[7], per.candidates[i, 7])
        return x, (per.palm_offset[i] if same else None)

    u_cand = torch.stack([encode(int(i)) for i in cand]).numpy()
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij"), -1).reshape(-1, 2)

    seen: dict[int, set] = {}  # member row → grasps it has run

    def ok(b: int, u: np.ndarray, k: int) -> bool:
        x, s = decode(u, k)
        return runner.executed(x, s)[0] not in seen.get(b, ()) and runner.plannable(x, s)

    def as_executed(u: np.ndarray, k: int) -> np.ndarray:
        """u with its standoff coordinate moved to the standoff the robot runs (grown by the table stop;
        clipped to the range), so the GP is told the grasp executed."""
        x, s = decode(u, k)
        d = runner.executed(x, s)[1]
        out = u.copy()
        out[7] = np.clip((d - st.standoff_range[0]) / (st.standoff_range[1] - st.standoff_range[0]), 0, 1)
        return out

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
                alts = np.concatenate([np.c_[np.repeat(u[None, :6], len(grid), 0), grid], u_cand])
                ks = np.r_[np.full(len(grid), k), np.arange(len(cand))]
                order = np.argsort(((alts - u) ** 2).sum(1), kind="stable")[:st.plan_checks]
                for j in order:
                    if ok(b, alts[j], int(ks[j])):
                        u, k = alts[j], int(ks[j])
                        break
            out[b] = torch.from_numpy(as_executed(u, k))
        return out

    initial_u = [encode(i) for i in firsts]

    ran: dict[int, list[tuple[int, list[float]]]] = {}  # member row → (candidate, grasp executed) per trial

    def objective(U: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(len(U), dtype=torch.float64)
        idx = domain.index_of(U).numpy()
        for b, u in enumerate(U.numpy()):
            x, s = decode(u, int(idx[b]))
            key, d = runner.executed(x, s)
            seen.setdefault(b, set()).add(key)
            ran.setdefault(b, []).append((int(cand[idx[b]]), np.round(np.r_[x[:7], d], 5).tolist()))
            out[b] = runner.run(x, s).score
        return out

    scalar = st.lengthscale or bo.lengthscale
    ls = unit_lengthscales(st.lengthscales, lo, hi, st.roll_range, st.standoff_range) if st.lengthscales else scalar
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
