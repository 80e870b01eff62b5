"""The emulation study's secondary outcomes from its per-unit results (``units.csv``, #31 item 4).

``units.csv`` has one row per unit, method and run: the trial of the first Success (0: none within the
trials) and the best score.  From it, per method, pair-level like the primary test
(:mod:`.clustered`: units cluster by their object–task pair):

* **time to first success** — the survival curve S(t), the share of runs still without a Success after
  trial t (t = 1 … trials; nothing is censored before the last trial, so it is the empirical curve), with
  a pair-clustered bootstrap band per trial; and the restricted mean, the mean trials to a Success with a
  run that never succeeds counted as trials + 1;
* **best score** — the mean over runs of the best score within the trials;
* against top-10 for each, the mean paired difference per unit, its pair-clustered interval and the
  pair-level sign-flip p, Holm-adjusted across the methods of one outcome (both secondary: the verdict is
  the primary test's alone).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BadData, MissingInput
from .clustered import cluster_bootstrap, holm, pair_means, signflip_p

COLUMNS = ("unit", "method", "run", "first_success", "best")
MAX_BYTES = 64 << 20  # a study's units.csv is ~100 kB; refuse anything far larger before reading it


def read_units(path: str | Path, trials: int) -> dict[str, dict[str, np.ndarray]]:
    """``units.csv`` → {method: {"first": [units, runs], "best": [units, runs]}} with every method on the
    same units in the same order (``"units"``: their names); a malformed file raises naming it."""
    p = Path(path)
    if not p.is_file():
        raise MissingInput(f"{p} is missing")
    if p.stat().st_size > MAX_BYTES:
        raise BadData(f"{p}: {p.stat().st_size:,} bytes, over the {MAX_BYTES:,} a study's units.csv may have")
    table: dict[str, dict[str, dict[int, tuple[int, float]]]] = {}
    with p.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise BadData(f"{p}: columns {reader.fieldnames}, expected {list(COLUMNS)}")
        for i, row in enumerate(reader, start=2):
            try:
                first, best, run = int(row["first_success"]), float(row["best"]), int(row["run"])
            except ValueError:
                raise BadData(f"{p}:{i}: not a number in {row}") from None
            if not (0 <= first <= trials and 0.0 <= best <= 4.0 and run >= 0):
                raise BadData(f"{p}:{i}: first_success must lie in 0..{trials}, best in 0..4 ({row})")
            table.setdefault(row["method"], {}).setdefault(row["unit"], {})[run] = (first, best)
    units = sorted(next(iter(table.values()), {}))
    out: dict[str, dict[str, np.ndarray]] = {}
    for m, by_unit in table.items():
        if sorted(by_unit) != units or len({len(r) for r in by_unit.values()}) != 1:
            raise BadData(f"{p}: method {m} does not have the same units and runs as the others")
        arr = np.array([[by_unit[u][r] for r in sorted(by_unit[u])] for u in units], dtype=np.float64)
        out[m] = {"first": arr[..., 0].astype(int), "best": arr[..., 1]}
    if not out:
        raise BadData(f"{p}: no rows")
    return {"units": np.array(units), **out}


def survival(first: np.ndarray, trials: int) -> np.ndarray:
    """[units, trials]: per unit the share of its runs without a Success after trial t = 1 … trials."""
    t = np.arange(1, trials + 1)
    never = first[..., None] == 0
    return ((first[..., None] > t) | never).mean(axis=1)


def _versus(x: dict[str, np.ndarray], ref: str, pairs: list[str], seed: int) -> dict[str, dict]:
    out, ps = {}, {}
    for m in [m for m in x if m != ref]:
        d = x[m] - x[ref]
        mean, ci = cluster_bootstrap(d, pairs, seed=seed)
        ps[m] = signflip_p(pair_means(d, pairs))
        out[m] = {"diff": round(mean, 4), "ci95": [round(v, 4) for v in ci], "p_unadjusted": round(ps[m], 5)}
    for m, p in zip(ps, holm(list(ps.values()))):
        out[m]["p"] = round(float(p), 5)
    return out


def outcomes(data: dict[str, Any], trials: int, seed: int = 0, ref: str = "topk") -> dict[str, Any]:
    """The secondary outcomes (module docstring) of :func:`read_units`' data."""
    pairs = [u.split("/", 1)[1] for u in data["units"]]
    methods = [m for m in data if m != "units"]
    rmst = {m: np.where(data[m]["first"] > 0, data[m]["first"], trials + 1).mean(axis=1) for m in methods}
    best = {m: data[m]["best"].mean(axis=1) for m in methods}
    curves = {}
    for m in methods:
        s = survival(data[m]["first"], trials)
        bands = [cluster_bootstrap(s[:, k], pairs, seed=seed) for k in range(trials)]
        curves[m] = {"s": [round(b[0], 4) for b in bands], "ci95": [[round(v, 4) for v in b[1]] for b in bands]}
    out: dict[str, Any] = {"units": len(pairs), "pairs": len(set(pairs)), "trials": trials, "survival": curves}
    for name, x in (("trials_to_success", rmst), ("best_score", best)):
        per = {}
        for m in methods:
            mean, ci = cluster_bootstrap(x[m], pairs, seed=seed)
            per[m] = {"mean": round(mean, 4), "ci95": [round(v, 4) for v in ci]}
        if ref in x:
            for m, v in _versus(x, ref, pairs, seed).items():
                per[m][f"vs_{ref}"] = v
        out[name] = per
    return out


def plot_survival(out: dict[str, Any], path: str | Path, title: str) -> Path:
    """S(t) per method with its pair-clustered band; top-10 black, the BO methods in the BO figures' styles."""
    from ..bo.curves import LABEL, STYLE  # lazy: the BO figures' styles, only for this figure
    from ..plotting import pyplot, save_png  # lazy: matplotlib, only for the figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=120)
    t = np.arange(0, out["trials"] + 1)  # S(0) = 1: nothing has been tried
    for m, c in out["survival"].items():
        colour, dash = ("k", "-") if m == "topk" else STYLE.get(m, (None, "-"))
        lo, hi = np.array([[1.0, 1.0], *c["ci95"]]).T
        s = [1.0, *c["s"]]
        ax.step(t, s, where="post", color=colour, ls=dash, lw=1.7, label="top-10" if m == "topk" else LABEL.get(m, m))
        ax.fill_between(t, lo, hi, step="post", color=colour, alpha=0.12, lw=0)
    ax.set_xlabel("trial")
    ax.set_ylabel("runs without a Success yet\n(pair-clustered 95 % band)", fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_xticks(t)
    ax.set_xlim(0, out["trials"])
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return save_png(fig, path, bbox_inches="tight")
