"""Calibrating the emulated cell against the paper's hardware table (#31, item 3).

The only real-robot data there is: Table 3, the robot's top-10 on 15 object–task pairs, ten executions
each, scored 1–4 (:data:`bakgrasp.paper.TABLE3`).  Declared in ``emulate.calibration`` before any
calibration run:

* a **split** of the 15 pairs: ``fit_pairs`` (8) and ``check_pairs`` (7), disjoint and covering the table;
* the **free dials** with physically plausible levels, searched as a full grid;
* the **target**: the per-execution distribution of top-10's scores over the classes
  :data:`CLASSES` (below 2: no plan or no lift; 2; 3; 4), pooled over the fit pairs; the **loss**: the
  total-variation distance between the cell's distribution and the paper's (half the L1 distance).

:func:`fit` evaluates every grid point on the fit pairs and reads the paper's rows through a
:class:`PaperTable` opened for the fit pairs only, so no check pair can reach the choice — asked for, it
raises.  Ties go to the grid point nearest the defaults (the grid's middle levels), then to grid order.
:func:`check` then judges the chosen point on the check pairs: top-10's per-execution P(score 4) and the
share of units with a 4 within their ten trials, each with a pair-clustered bootstrap interval
(:func:`.clustered.cluster_bootstrap`), beside the paper's own figures on those pairs; the cell's
defaults are judged there too, and :func:`adopt` says whether the chosen point replaces them.  The
split is :func:`mass_split`'s: by object, stratified by mass (the second declaration; the first, a
seeded split of the pairs, put every heavy object but one in the check set).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .. import paper
from ..catalog import EOD
from .clustered import cluster_bootstrap

CLASSES = ("below 2", "2", "3", "4")  # no plan (0-0.99) and no lift (1) together: the paper has no plan failures


def classes(scores: Sequence[float]) -> np.ndarray:
    """Shares of ``scores`` in each of :data:`CLASSES`."""
    s = np.floor(np.asarray(scores, dtype=np.float64))
    if s.size == 0:
        raise ValueError("no scores to classify")
    return np.array([(s < 2).mean(), (s == 2).mean(), (s == 3).mean(), (s >= 4).mean()])


def tv(p: np.ndarray, q: np.ndarray) -> float:
    """Total-variation distance of two distributions over the same classes."""
    return 0.5 * float(np.abs(np.asarray(p) - np.asarray(q)).sum())


def mass_split(seed: int, heavy_kg: float, fit_heavy: int, fit_light: int) -> tuple[list[str], list[str]]:
    """Table 3's pairs split by object (an object's pairs all on one side, so the check's objects are new
    to the fit) and stratified by mass: the objects whose documented mass range has its middle at
    ``heavy_kg`` or more are *heavy*; ``numpy.random.default_rng(seed)`` permutes the heavy objects, then
    the light ones (each in Table 3's order); the first ``fit_heavy`` heavy and ``fit_light`` light objects
    give the fit pairs, the rest the check pairs (both in Table 3's order)."""
    objects = list(dict.fromkeys(pair.split("/", 1)[0] for pair in paper.TABLE3))
    heavy = [o for o in objects if sum(EOD[o].mass) / 2 >= heavy_kg]
    light = [o for o in objects if o not in heavy]
    rng = np.random.default_rng(seed)
    heavy = [heavy[i] for i in rng.permutation(len(heavy))]
    light = [light[i] for i in rng.permutation(len(light))]
    fit = set(heavy[:fit_heavy]) | set(light[:fit_light])
    return (
        [pair for pair in paper.TABLE3 if pair.split("/", 1)[0] in fit],
        [pair for pair in paper.TABLE3 if pair.split("/", 1)[0] not in fit],
    )


class PaperTable:
    """Table 3's rows, readable only for the pairs it was opened for (the split's discipline)."""

    def __init__(self, pairs: Sequence[str]):
        unknown = sorted(set(pairs) - set(paper.TABLE3))
        if unknown:
            raise ValueError(f"not in the paper's Table 3: {', '.join(unknown)}")
        self.allowed = frozenset(pairs)
        self.read: set[str] = set()

    def scores(self, pair: str) -> tuple[int, ...]:
        if pair not in self.allowed:
            raise PermissionError(f"Table 3's row {pair} was not opened for this use (open: {sorted(self.allowed)})")
        self.read.add(pair)
        return paper.TABLE3[pair]

    def pooled(self) -> np.ndarray:
        """The class shares over every opened pair's executions."""
        return classes([s for pair in sorted(self.allowed) for s in self.scores(pair)])


@dataclass(frozen=True)
class Dial:
    key: str  # dotted, under ``emulate`` (e.g. ``cell.standoff_slip``)
    levels: tuple[Any, ...]


def grid(dials: Sequence[Dial]) -> list[dict[str, Any]]:
    """Every combination of the dials' levels, in order (the last dial fastest)."""
    return [dict(zip([d.key for d in dials], combo)) for combo in itertools.product(*(d.levels for d in dials))]


def distance_from_middle(point: dict[str, Any], dials: Sequence[Dial]) -> int:
    """How many level steps ``point`` lies from the grid's middle levels (the defaults), summed over dials."""
    return sum(abs(list(d.levels).index(point[d.key]) - (len(d.levels) - 1) // 2) for d in dials)


Evaluate = Callable[[dict[str, Any], Sequence[str]], dict[str, tuple[str, list[float]]]]
"""(grid point, pairs) → {unit: (its pair, top-10's scores in rank order)} on the cell."""


def fit(dials: Sequence[Dial], evaluate: Evaluate, table: PaperTable) -> dict[str, Any]:
    """Every grid point evaluated on the pairs ``table`` is open for, its loss against their pooled scores;
    the chosen point (least loss; ties: nearest the defaults, then grid order)."""
    target = table.pooled()
    rows = []
    for point in grid(dials):
        units = evaluate(point, sorted(table.allowed))
        stray = sorted({pair for pair, _ in units.values()} - table.allowed)
        if stray:
            raise PermissionError(f"the fit was given units of pairs it may not read: {', '.join(stray)}")
        got = classes([s for _, sc in units.values() for s in sc])
        rows.append(
            {"point": point, "shares": got.round(4).tolist(), "loss": round(tv(got, target), 6), "units": len(units)}
        )
    best = min(range(len(rows)), key=lambda i: (rows[i]["loss"], distance_from_middle(rows[i]["point"], dials), i))
    return {"target": target.round(4).tolist(), "grid": rows, "chosen": rows[best]["point"], "loss": rows[best]["loss"]}


def check(units: dict[str, tuple[str, list[float]]], table: PaperTable, resamples: int = 4000) -> dict[str, Any]:
    """The chosen point on the check pairs: per-execution P(score 4) and success within the ten trials
    (a unit with a 4), pair-clustered bootstrap 95 % intervals, the class shares; the paper's figures on
    the same pairs beside them."""
    keys = sorted(units)
    pairs = [units[k][0] for k in keys]
    four = np.array([np.mean(np.floor(units[k][1]) >= 4) for k in keys])
    within = np.array([float(np.any(np.floor(units[k][1]) >= 4)) for k in keys])
    p4, p4_ci = cluster_bootstrap(four, pairs, resamples)
    sw, sw_ci = cluster_bootstrap(within, pairs, resamples)
    rows = {pair: np.asarray(table.scores(pair)) for pair in sorted(set(pairs))}
    return {
        "units": len(keys),
        "pairs": sorted(set(pairs)),
        "p_score4": round(p4, 4),
        "p_score4_ci": [round(v, 4) for v in p4_ci],
        "success_within_10": round(sw, 4),
        "success_within_10_ci": [round(v, 4) for v in sw_ci],
        "shares": classes([s for k in keys for s in units[k][1]]).round(4).tolist(),
        "paper": {
            "p_score4": round(float(np.mean([(r >= 4).mean() for r in rows.values()])), 4),
            "success_within_10": round(float(np.mean([(r >= 4).any() for r in rows.values()])), 4),
            "shares": classes(np.concatenate(list(rows.values()))).round(4).tolist(),
        },
    }


def adopt(chosen: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The declared adoption rule: the chosen point replaces the cell's defaults when, on the check pairs,
    its per-execution score classes lie nearer the robot's than the defaults' do (total variation; a tie
    keeps the defaults).  ``chosen`` and ``defaults`` are :func:`check`'s results on the same check units."""
    near = {
        name: tv(np.asarray(c["shares"]), np.asarray(c["paper"]["shares"]))
        for name, c in (("chosen", chosen), ("defaults", defaults))
    }
    return {
        "rule": "adopt the chosen point iff its check-pair score classes are nearer the robot's (total variation) "
        "than the defaults'",
        "tv_chosen": round(near["chosen"], 4),
        "tv_defaults": round(near["defaults"], 4),
        "adopted": near["chosen"] < near["defaults"],
    }
