"""The agreement ladder (#31): where the dataset simulator and the emulated robot part ways.

One seeded sample of a unit's candidates — the planner's pool ranked as top-10 ranks it (ξ̂2, highest
first), the same number drawn from every rank bin — goes through five rungs, each adding one thing to the
rung before it:

=============  ========================================================================================
``dataset``    the dataset simulator (:func:`~bakgrasp.sim.kinematic.close_kinematic`) on the *true* mesh:
               approach to the first contact, back off by d, close.  Score: collision 0, no contact or
               one finger 1, both fingers on a part the task avoids 3, else 4 (it has no lift)
``gripper``    physics: the cell's gripper alone closes on the true object and lifts it (:meth:`Cell.execute`
               with ``alone``: the approach (guarded if ``cell.guard``) from pre-grasp to the dataset's palm
               pose, no table, no arm, the object weightless until the fingers close), scored 1–4 by
               :func:`.cell.judge`
``cell``       + the table, gravity on approach and the arm's plan, still at the true mesh's palm offset
               (plan failures score below 1, No plan)
``perceived``  + perception: the palm offset from the reconstruction, as the robot runs it
``replaced``   + the operator's re-placement of the object before the execution (:func:`.study.replacement`)
=============  ========================================================================================

A rung's *success* is a score of 4.  Per rung: success overall, by rank bin and by standoff bin of 1 cm (Wilson 95 %
intervals), the rank trend — the slope of a logistic regression of success on the rank's fraction of
the pool (0 = the network's first choice, 1 = its last) with unit-clustered 95 % intervals — and the
agreement with the rung before it (share of candidates with the same success, Cohen's κ, the score
classes' confusion matrix).  The rule, stated before any run: **the rank paradox appears at the first
rung whose slope's interval lies above 0** (success rises as the network likes a grasp less).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .. import catalog
from ..grasp import Grasps
from ..sim.kinematic import COLLISION, GRASP, OUTCOMES, close_kinematic

RUNGS = ("dataset", "gripper", "cell", "perceived", "replaced")
ADDS = {
    "dataset": "the dataset simulator (kinematic) on the true mesh",
    "gripper": "physics: the gripper alone approaches, closes and lifts the true object (no table or arm)",
    "cell": "+ table, gravity on approach and the arm's plan (the true mesh's palm offset)",
    "perceived": "+ perception: the palm offset from the reconstruction",
    "replaced": "+ the operator's re-placement before the execution",
}
STANDOFF_BINS = 3  # standoff bins of 1 cm: 0–1, 1–2, 2–3 cm (3 cm and beyond in the last)
CLASSES = ("no plan", "no lift", "lift failed", "wrong grasp", "success")  # floor(score)


def stratified(n_pool: int, per_unit: int, bins: int, rng: np.random.Generator) -> np.ndarray:
    """Ranks (0-based, ascending) of ``per_unit`` candidates of a pool of ``n_pool``: the pool's ranks
    split into ``bins`` equal bins, as many drawn from each without replacement (all of a bin smaller than
    its share; the remainder to the first bins)."""
    edges = np.linspace(0, n_pool, bins + 1).round().astype(int)
    share = np.full(bins, per_unit // bins) + (np.arange(bins) < per_unit % bins)
    out = [
        rng.choice(np.arange(a, b), size=min(int(k), b - a), replace=False)
        for a, b, k in zip(edges[:-1], edges[1:], share)
        if b > a
    ]
    return np.sort(np.concatenate(out)) if out else np.zeros(0, dtype=int)


def dataset_score(outcome: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """The dataset rung's 0–4 score from the kinematic outcome (``sim.kinematic`` codes) and whether a
    contact lies on a part the task avoids."""
    s = np.where(outcome == COLLISION, 0.0, 1.0)
    return np.where(outcome == GRASP, np.where(bad, 3.0, 4.0), s)


def wilson(k: int, n: int) -> list[float]:
    """Wilson 95 % interval of k successes in n (statsmodels)."""
    from statsmodels.stats.proportion import proportion_confint  # lazy: statsmodels loads slowly

    if n == 0:
        return [None, None]  # undefined: strict JSON has no NaN
    lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
    return [round(float(lo), 4), round(float(hi), 4)]


def rate(success: np.ndarray) -> dict:
    k, n = int(success.sum()), int(len(success))
    return {"n": n, "success": round(k / n, 4) if n else None, "ci": wilson(k, n)}


def rank_trend(success: np.ndarray, rank_frac: np.ndarray, groups: np.ndarray) -> dict:
    """Logistic regression of success on the rank's fraction of the pool, 95 % intervals clustered by
    unit (statsmodels GLM, cluster-robust covariance): slope > 0 means the network's favourites fail more."""
    import statsmodels.api as sm  # lazy: statsmodels loads slowly

    if len(np.unique(success)) < 2 or len(np.unique(groups)) < 2:
        return {"slope": None, "ci": [None, None], "p": None}  # one class or one unit: no trend to fit
    X = sm.add_constant(rank_frac.astype(float))
    fit = sm.GLM(success.astype(float), X, family=sm.families.Binomial()).fit(
        cov_type="cluster", cov_kwds={"groups": groups}
    )
    lo, hi = fit.conf_int()[1]
    return {
        "slope": round(float(fit.params[1]), 4),
        "ci": [round(float(lo), 4), round(float(hi), 4)],
        "p": round(float(fit.pvalues[1]), 4),
    }


def agreement(prev: np.ndarray, cur: np.ndarray) -> dict:
    """Agreement of two rungs' scores on the same candidates: success (score 4) and score classes."""
    from sklearn.metrics import cohen_kappa_score, confusion_matrix  # lazy: scikit-learn loads slowly

    a, b = prev >= 4.0, cur >= 4.0
    ca, cb = np.floor(prev).astype(int), np.floor(cur).astype(int)
    kappa = float(cohen_kappa_score(a, b)) if len(np.unique(np.r_[a, b])) > 1 else None
    return {
        "same_success": round(float((a == b).mean()), 4),
        "kappa": None if kappa is None else round(kappa, 4),
        "gained": int((~a & b).sum()),  # success here, not on the rung before
        "lost": int((a & ~b).sum()),
        "confusion": confusion_matrix(ca, cb, labels=range(len(CLASSES))).tolist(),  # rows: before
    }


def true_mesh_in(cell, origin: np.ndarray) -> np.ndarray:
    """The true object's vertices, as it rests in the cell, in a perception's frame (origin ``origin``)."""
    return cell.obj.world_vertices() - origin


def dataset_rung(cell, per, rows: np.ndarray, task: str, spec, sim, world):
    """(0–4 scores, kinematic result) of candidates ``rows`` of ``per`` closed by the dataset simulator on
    the true mesh (its settings ``sim``: pad grid and tolerances, as ``simulate`` runs them)."""
    o = cell.obj
    V = true_mesh_in(cell, per.origin)
    world.load_object(V, o.faces)
    try:
        res = close_kinematic(
            world,
            spec,
            per.candidates[rows],
            float(np.linalg.norm(V, axis=1).max()),
            pad_grid=sim.pad_grid,
            block_tol=sim.block_tol,
            patch_tol=sim.patch_tol,
        )
    finally:
        world.clear_object()
    N, F, K, _ = res.contact_points.shape
    R, t = pose_rt(o.pose)
    local = (np.nan_to_num(res.contact_points.reshape(-1, 3)) + per.origin - t) @ R  # the object's own frame
    ids = np.where(res.contact_mask.reshape(N, F * K), o.lookup(local).reshape(N, F * K), -1)
    avoid = [k for k, n in enumerate(o.part_names) if n in set(catalog.get(o.category).avoid[task])]
    return dataset_score(res.outcome, np.isin(ids, avoid).any(axis=1)), res


def pose_rt(pose) -> tuple[np.ndarray, np.ndarray]:
    return Rotation.from_quat(pose[1]).as_matrix(), np.asarray(pose[0], dtype=float)


def climb(cell, per, order: np.ndarray, picks: np.ndarray, bins: int, task: str, spec, sim, world, place) -> list[dict]:
    """One unit's picked candidates (ranks ``picks`` of the ranked pool ``order``, in ``bins`` rank bins)
    through every rung (module docstring); ``place(j)`` is the re-placement of the j-th pick."""
    rows = order[picks]
    a, res = dataset_rung(cell, per, rows, task, spec, sim, world)
    out = []
    for j, i in enumerate(rows):
        g = Grasps.from_array(per.candidates[i])
        xw = g.moved(per.origin).array()[0]
        s_true, s_per = float(res.palm_offset[j]), float(per.palm_offset[i])
        tries = {
            "gripper": cell.execute(xw, s_true, task, alone=True),
            "cell": cell.execute(xw, s_true, task),
            "perceived": cell.execute(xw, s_per, task),
            "replaced": cell.execute(xw, s_per, task, offset=place(j)),
        }
        out.append(
            {
                "rank": int(picks[j]),
                "rank_frac": round(float(picks[j]) / max(len(order) - 1, 1), 5),
                "rank_bin": int(picks[j] * bins // len(order)),
                "standoff": round(float(g.standoff[0]), 5),
                "palm_offset": {"true": round(s_true, 5), "perceived": round(s_per, 5)},
                "rungs": {
                    "dataset": {"score": float(a[j]), "reason": OUTCOMES[int(res.outcome[j])].replace("_", " ")},
                    **{
                        g: {"score": float(t.score), "reason": t.reason, "short": t.short, "pushed": t.pushed}
                        for g, t in tries.items()
                    },
                },
            }
        )
    return out


@dataclass(frozen=True)
class Records:
    """The ladder's candidates of all units, one row each."""

    unit: np.ndarray  # [N] str
    rank_frac: np.ndarray  # [N] rank / (pool − 1)
    rank_bin: np.ndarray  # [N] int
    standoff: np.ndarray  # [N] m
    scores: dict[str, np.ndarray]  # rung → [N]
    reasons: dict[str, np.ndarray]  # rung → [N] str
    approach: dict[str, np.ndarray]  # rung → [N, 2]: (m short of the planned pose, m the object was pushed)

    @classmethod
    def of(cls, units: dict[str, dict]) -> "Records":
        rows = [(u, c) for u, r in units.items() for c in r["candidates"]]
        return cls(
            unit=np.array([u for u, _ in rows]),
            rank_frac=np.array([c["rank_frac"] for _, c in rows], dtype=float),
            rank_bin=np.array([c["rank_bin"] for _, c in rows], dtype=int),
            standoff=np.array([c["standoff"] for _, c in rows], dtype=float),
            scores={g: np.array([c["rungs"][g]["score"] for _, c in rows], dtype=float) for g in RUNGS},
            reasons={g: np.array([c["rungs"][g]["reason"] for _, c in rows]) for g in RUNGS},
            approach={
                g: np.array([[c["rungs"][g].get(k, np.nan) for k in ("short", "pushed")] for _, c in rows], float)
                for g in RUNGS
            },
        )


def approach_counts(a: np.ndarray, over: float = 1e-3) -> dict | None:
    """Executions whose approach stopped more than ``over`` m short of the planned pose (the guard) and
    that pushed the object more than ``over`` m; None for a rung without an approach (the dataset's)."""
    if np.isnan(a).all():
        return None
    return {"stopped_short": int((a[:, 0] > over).sum()), "pushed": int((a[:, 1] > over).sum()), "over_m": over}


def summarise(rec: Records, bins: int) -> dict:
    """The ladder's statistics per rung (module docstring) and the rung where the rank paradox appears."""
    out, prev = {}, None
    cm = np.clip(np.floor(rec.standoff * 100 + 1e-6), 0, STANDOFF_BINS - 1).astype(int)  # the table stop grows d
    for g in RUNGS:
        s = rec.scores[g]
        ok = s >= 4.0
        reasons: dict[str, int] = {}
        for c, why in zip(np.floor(s).astype(int), rec.reasons[g]):
            key = CLASSES[c] + (f": {why.split(' at ')[0]}" if why else "")
            reasons[key] = reasons.get(key, 0) + 1
        out[g] = {
            "adds": ADDS[g],
            **rate(ok),
            "by_rank_bin": [rate(ok[rec.rank_bin == b]) for b in range(bins)],
            "by_standoff": {f"{b}–{b + 1} cm": rate(ok[cm == b]) for b in range(STANDOFF_BINS)},
            "rank_trend": rank_trend(ok, rec.rank_frac, rec.unit),
            "classes": {c: int((np.floor(s) == k).sum()) for k, c in enumerate(CLASSES)},
            "reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
            "approach": approach_counts(rec.approach[g]),
        }
        if prev is not None:
            out[g]["vs_previous"] = agreement(rec.scores[prev], s)
        prev = g
    paradox = next((g for g in RUNGS if (out[g]["rank_trend"]["ci"][0] or 0.0) > 0), None)
    return {"rungs": out, "paradox_rung": paradox, "candidates": int(len(rec.unit)), "units": len(set(rec.unit))}
