"""The paper's two robot experiments on one perceived object-task pair.

**Top-10** (paper Table 3): the candidates left after the table filter with ζ̂ > 0.5 (if fewer than
``min_candidates`` pass, the ``min_candidates`` with the highest ζ̂), the 10 with the highest ξ̂2 among
those the robot's planner can plan on the perceived scene (``plan_filter``; the paper's table has no
No-plan entries: planning failures were not executed), executed in that order.

**BO** (paper Sec. 4.4): control x = (p, n, ψ, d), (p, n) one of those candidates, ψ and d continuous
within the candidates' [min, max] (the grasp space's ranges, :class:`bakgrasp.grasp.SearchBox`) — ψ ∈ [0, π/2]
(the training grid's rolls 0, π/4, π/2: φ, the CNN's scores, is informed only there) and d ∈ [0, 3 cm]
(the paper's hardware runs cut the standoff from 4 to 3 cm); objective = the
execution score; the first three trials are the plannable candidates with the highest ξ̂1, ξ̂2 and ξ̂3 (paper: "after
filtering out planning
failures"; three distinct grasps: where one tops two scores the next best is taken); then BO up to ``trials`` with
``se`` (k_SE), ``phi`` (k_SE on φ =
the CNN's [ξ̂1, ξ̂2, ξ̂3] at x), ``bak`` (Bernoulli alternation of the two) and ``random``, over seeded
runs — on the batched engine of :mod:`bakgrasp.bo.engine` with a :class:`~bakgrasp.bo.domains.CandidateDomain`.
With ``plan_filter`` the robot's planner is a known constraint: a proposal it rejects (it sees only the
perceived scene) is moved to the nearest grasp it accepts before execution, and the GP is told the grasp
actually run — a departure from the paper, whose BO spent trials on No-plan proposals (``plan_filter:
false`` reproduces that).  A new (p, n, ψ, d) gets its palm pose from the kinematic approach on the reconstruction,
like every
candidate.  Executions are memoised by the grasp *executed* (world pose and palm offset), not the one
requested: requested standoffs that the table stop moves to one height are one execution, and BO's "already
tried" check and the GP both see the executed standoff.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..grasp import Grasps
from ..planner import GraspSession, Planner
from ..planner.perception import Perception, PerceptionSettings, feasible, stop_at_table
from ..schema import ExperimentSettings, GripperSpec, SessionSettings
from ..sim.kinematic import close_kinematic
from ..sim.world import SimWorld
from .cell import Attempt, Cell


def grasp_key(x: np.ndarray) -> tuple:
    """Memo key of a grasp (p, n, ψ, d): the same grasp to 1e-6 is the same execution."""
    return tuple(np.round(x, 6).tolist())


class PairRunner:
    """Executes grasps of one perceived pair on the cell, memoised."""

    def __init__(
        self,
        cell: Cell,
        per: Perception,
        task: str,
        spec: GripperSpec,
        world: SimWorld,
        max_standoff: float,
        checks: PerceptionSettings | None = None,
        reject_infeasible: bool = False,
        placement: Callable[[int, int], tuple[float, float, float]] | None = None,
    ):
        self.cell, self.per, self.task, self.spec, self.world = cell, per, task, spec, world
        # (run, trial) → the object's re-placement before that execution (:func:`.study.replacement`); None:
        # every execution on the settled pose, so an execution is a function of the grasp alone
        self.placement = placement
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
                x, res = stop_at_table(
                    self.world, self.spec, x, res, per.origin, per.plane, self.checks, self.radius, self.max_standoff
                )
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
            self.plans[key] = ok and self.cell.planner.plan(xw, s)[0] >= 1.0
        return self.plans[key]

    def candidate_plannable(self, i: int) -> bool:
        return self.plannable(self.per.candidates[i], self.per.palm_offset[i])

    def run(self, x_local: np.ndarray, palm_offset: float | None = None, slot: tuple[int, int] = (0, 0)) -> Attempt:
        """Execute (memoised) one grasp as trial ``slot`` = (run, trial); a new one (``palm_offset`` None)
        gets its palm pose from the reconstruction and, with ``reject_infeasible``, is rejected unexecuted
        (score 0, no plan) when it fails the candidates' checks — the robot does not run what its own planner
        flags.  With ``placement`` the object is re-placed for the slot first, and the memo is per slot
        (methods share an execution only where run, trial and grasp agree: the shared first trials)."""
        key, xw, s, ok = self._prepare(x_local, palm_offset)
        offset = None if self.placement is None else self.placement(*slot)
        memo = key if offset is None else (key, tuple(slot))
        if memo not in self.cache:
            if self.reject and not ok:
                self.cache[memo] = Attempt(0.0, 0.0, reason="rejected: fails the checks on the reconstruction")
            else:
                self.cache[memo] = self.cell.execute(xw, s, self.task, offset)
            self.log.append((xw, s, self.cache[memo]))
        return self.cache[memo]


def run_topk(
    runner: PairRunner,
    planner: Planner,
    per: Perception,
    F: np.ndarray,
    task: str,
    k: int,
    plan_filter: bool = True,
    runs: int = 1,
) -> list[list[float]]:
    """Paper Table 3: the planner's top-k (plannable ones when ``plan_filter``) executed in order, once per
    run (the runs differ only where the object is re-placed) → scores [runs][≤ k]."""
    accept = runner.candidate_plannable if plan_filter else None
    ranked = planner.top(per, F, task, k, accept)
    return [
        [runner.run(per.candidates[i], per.palm_offset[i], (r, t)).score for t, i in enumerate(ranked.index)]
        for r in range(runs)
    ]


def session_settings(st: ExperimentSettings, gp: SessionSettings) -> SessionSettings:
    """The emulated experiments' BO as grasp-session settings (the method list is the session's members):
    the experiments' trials and checks, the planner session's lengthscale priors (``gp``; one setting for
    both); a proposal no plannable grasp replaces is executed anyway (``unaccepted: keep``): the cell scores
    it No plan, as the robot's protocol counts it."""
    return gp.replace(
        method=st.methods[0], trials=st.trials, n_init=st.n_init, repair_checks=st.plan_checks, unaccepted="keep"
    )


def run_bo(
    runner: PairRunner,
    planner: Planner,
    per: Perception,
    F: np.ndarray,
    task: str,
    st: ExperimentSettings,
    gp: SessionSettings,
    pair_seed: int,
) -> tuple[dict[str, np.ndarray], dict[str, list[dict]]]:
    """({method: best score so far per trial [runs, trials]}, {method: per run its trace}) (module
    docstring): one :class:`~bakgrasp.planner.session.GraspSession` with every run × method as a member,
    driven as a robot drives one — ask, execute on the cell, tell.  A trace lists per trial the kernel used
    ("init", "random", "se", "phi"), the candidate index of its (p, n), the object-frame grasp run (p, n, ψ,
    d; the executed standoff) and the score."""
    accept = (lambda c: runner.plannable(c.request, c.request_palm)) if st.plan_filter else None
    session = GraspSession.from_perception(
        planner,
        per,
        F,
        task,
        {"kind": "emulated depth image"},
        st.methods,
        st.runs,
        pair_seed,
        session_settings(st, gp),
        accept=accept,
        repair=st.plan_filter,
    )
    while not session.done:
        proposals = session.ask_batch()
        session.tell_batch(
            [runner.run(p.request, p.request_palm, (session.members[p.member].run, p.trial)).score for p in proposals]
        )
    res = session.engine.result()
    best = res.best_so_far().numpy()
    out: dict[str, np.ndarray] = {}
    traces: dict[str, list[dict]] = {}
    for m in st.methods:
        rows = [b for b, mem in enumerate(session.members) if mem.method == m]
        out[m] = best[rows]
        traces[m] = []
        for b in rows:
            trials = session.member_trials(b)
            grasps = [
                np.round(
                    Grasps.from_array(np.asarray(t["request"]))
                    .replace(standoff=Grasps.from_array(np.asarray(t["executed"])).standoff)
                    .array()[0],
                    5,
                ).tolist()
                for t in trials
            ]
            traces[m].append(
                {
                    "kernel": [str(k) for k in res.kernel_used[b]],
                    "candidate": [int(t["pool_candidate"]) for t in trials],
                    "grasp": grasps,
                    "score": [float(y) for y in res.Y[b].numpy()],
                }
            )
    return out, traces
