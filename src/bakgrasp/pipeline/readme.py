"""README's and docs/results.md's figures from the committed reports: ``python -m bakgrasp.pipeline.readme [--check]``.

The pages (:data:`PAGES`) hold blocks between ``<!-- BEGIN generated: NAME -->`` and
``<!-- END generated: NAME -->``; each NAME is a function here that reads report files under ``reports/`` and returns
the block's
markdown.  ``make readme`` rewrites every block; ``make readme-check`` (and the test suite) exits
non-zero, showing the difference, when a page and the reports disagree — a figure cannot drift from the
file it comes from.  A block whose report is missing says so on the page instead of a stale number.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import difflib
import io
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from .. import catalog, paper
from ..io import atomic_open, read_json

BLOCK = re.compile(
    r"(<!-- BEGIN generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- END generated: (?P=name) -->)", re.S
)
PAPER_TASK, PAPER_XI = paper.TASK, paper.XI
QUICK_GOALS = {"maxF1": 0.8, "MAP": 0.85, "RMSE": 0.25}
TABLES: dict[str, Callable[[Path], str]] = {}


def table(name: str):
    def reg(fn: Callable[[Path], str]) -> Callable[[Path], str]:
        TABLES[name] = fn
        return fn

    return reg


def _f(v: float | None, nd: int = 3) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def _pct(v: float) -> str:
    return f"{100 * v:.0f} %" if abs(100 * v - round(100 * v)) < 0.05 else f"{100 * v:.1f} %"


# ------------------------------------------------------------------ learning


def all_positive(v: dict) -> tuple[float, float] | None:
    """(maxF1, MAP) of predicting "suitable" everywhere, as the evaluation report gives it (``chance``)."""
    c = v.get("chance")
    return None if not c or c["MAP"] is None else (c["maxF1"], c["MAP"])


def _ci(v, pct: bool = False) -> str:
    if not v or v[0] is None:
        return ""
    return f" [{100 * v[0]:.0f}, {100 * v[1]:.0f}]" if pct else f" [{v[0]:.3f}, {v[1]:.3f}]"


def learning_tables(ev: dict) -> str:
    """The task and stability tables of one evaluation report: ours with 95 % intervals (when the report has
    them), the chance level (all-positive predictor), the geometric baseline, the paper's."""
    has_base = any("baseline" in v for v in ev["task"].values())
    lines = [
        "| Task | maxF1 | MAP | chance maxF1 / MAP | "
        + ("baseline maxF1 / MAP | " if has_base else "")
        + "paper maxF1 | paper MAP |",
        "|---|---|---|---|" + ("---|" if has_base else "") + "---|---|",
    ]
    chance = {t: all_positive(v) for t, v in ev["task"].items()}
    tasks = [t for t in PAPER_TASK if t != "overall" and chance.get(t)]
    if tasks:
        chance["mean"] = tuple(float(np.mean([chance[t][i] for t in tasks])) for i in (0, 1))
    for t in (*PAPER_TASK, "mean"):
        if t not in ev["task"]:
            continue
        v = ev["task"][t]
        p = tuple(f"{x:.3f}" for x in PAPER_TASK[t]) if t in PAPER_TASK else ("–", "–")
        c = chance.get(t)
        c = "–" if c is None else f"{c[0]:.3f} / {c[1]:.3f}"
        ci = v.get("ci95", {})
        a, b = f"{_f(v['maxF1'])}{_ci(ci.get('maxF1'))}", f"{_f(v['MAP'])}{_ci(ci.get('MAP'))}"
        if t in ("overall", "mean"):
            t, a, b = f"**{t}**", f"**{a}**", f"**{b}**"
        base = ""
        if has_base:
            bl = v.get("baseline")
            base = ("–" if not bl else f"{_f(bl['maxF1'])} / {_f(bl['MAP'])}") + " | "
        lines.append(f"| {t} | {a} | {b} | {c} | {base}{p[0]} | {p[1]} |")
    k = next(key for key in ev["stability"]["xi1"] if key.startswith("P@") and not key.endswith("random"))
    lines += [
        "",
        "| Stability | RMSE | " + ("baseline RMSE | " if has_base else "") + f"{k} (random ranking) | "
        "paper RMSE | paper P@100 |",
        "|---|---|" + ("---|" if has_base else "") + "---|---|---|",
    ]
    for x, v in ev["stability"].items():
        p = tuple(f"{v:.3f}" for v in PAPER_XI[x])
        ci = v.get("ci95", {})
        base = f"{_f(v['baseline']['RMSE'])} | " if has_base and "baseline" in v else ("– | " if has_base else "")
        lines.append(
            f"| ξ{x[-1]} | {_f(v['RMSE'])}{_ci(ci.get('RMSE'))} | {base}{_f(v[k])}{_ci(ci.get(k))} "
            f"({_f(v[k + '_random'])}) | {p[0]} | {p[1]} |"
        )
    if "novelty" in ev:
        nv = ev["novelty"]
        lines += [
            "",
            f"Protocol `{ev.get('protocol', 'objects')}`; test objects' nearest-training voxel IoU: median "
            f"{nv['iou_median']:.3f} (10–90 %: {nv['iou_q10']:.3f}–{nv['iou_q90']:.3f}). Intervals: 95 % bootstrap "
            "over test objects (none where a task has one test object); chance: the all-positive predictor; "
            "baseline: nearest-neighbour transfer from the most similar training object (docs/metrics.md).",
        ]
    return "\n".join(lines)


@table("quick-learning")
def quick_learning(root: Path) -> str:
    ev, tr = read_json(root / "reports/synthetic_eval.json"), read_json(root / "reports/train.json")
    sh = read_json(root / "reports/shard.json")
    o = ev["task"]["overall"]
    worst = max(v["RMSE"] for v in ev["stability"].values())
    above = all(
        v["MAP"] is not None and v["MAP"] > all_positive(v)[1]
        for t, v in ev["task"].items()
        if t not in ("overall", "mean") and all_positive(v)
    )
    checks = {
        "overall maxF1 ≥ 0.8": o["maxF1"] >= QUICK_GOALS["maxF1"],
        "overall MAP ≥ 0.85": o["MAP"] >= QUICK_GOALS["MAP"],
        "every ξ RMSE ≤ 0.25": worst <= QUICK_GOALS["RMSE"],
        "every task's MAP above its all-positive MAP": above,
    }
    missed = [k for k, ok in checks.items() if not ok]
    m = tr.get("machine")
    made = (
        f"; trained in {m['precision']} on {m['cpu']}, {'with' if m['bf16_instructions'] else 'without'} bf16 "
        "instructions"
        if m
        else "; the machine was not recorded"
    )
    head = (
        f"Quick profile (`make repro`: {sh['objects']} objects, {sh['splits']['train']} train / {sh['splits']['val']} "
        f"val / {sh['splits']['test']} test; {tr['epochs']} epochs, best epoch {tr['best_epoch']}{made}), test split "
        f"(`reports/synthetic_eval.json`):"
    )
    verdict = (
        "The quick goals (overall maxF1 ≥ 0.8, overall MAP ≥ 0.85, every ξ RMSE ≤ 0.25, every task's MAP "
        "above its all-positive level) hold."
        if not missed
        else f"**The quick goals do not all hold**: {', '.join(missed)} is missed (overall maxF1 {_f(o['maxF1'])}, "
        f"MAP {_f(o['MAP'])}, largest ξ RMSE {_f(worst)})."
    )
    return "\n".join([head, "", learning_tables(ev), "", verdict + " " + baseline_verdict(ev)])


def baseline_verdict(ev: dict) -> str:
    """Where the network stands against the baselines: from the paired verdicts when the report has them,
    else the nearest-neighbour transfer's MAP per task and overall."""
    judged = [(label, _comparison(ev, where)) for label, where in VERDICT_ROWS]
    judged = [(label, c) for label, c in judged if c]
    if judged:
        by = {
            v: [label for label, c in judged if c["verdict"] == v] for v in ("ahead", "behind", "no difference shown")
        }
        return (
            "Against every baseline (nearest, soft k-NN and local-geometry transfer; paired 95 % intervals) the "
            f"network is ahead on {', '.join(by['ahead']) or 'nothing'}, behind on "
            f"{', '.join(by['behind']) or 'nothing'}; no difference is shown on "
            f"{', '.join(by['no difference shown']) or 'nothing'}."
        )
    rows = [(t, v) for t, v in ev["task"].items() if t not in ("mean",) and v.get("baseline") and v["MAP"] is not None]
    if not rows:
        return ""
    below = [
        t for t, v in rows if t != "overall" and v["baseline"]["MAP"] is not None and v["MAP"] < v["baseline"]["MAP"]
    ]
    o = ev["task"].get("overall", {})
    side = "below" if o.get("baseline") and o["MAP"] < o["baseline"]["MAP"] else "above"
    return (
        f"Against the geometric baseline the network's MAP is lower on {len(below)} of {len(rows) - 1} tasks "
        f"({', '.join(below) or 'none'}) and {side} it overall: on this test set, copying the labels of the nearest "
        "training object's grasps is " + ("as good or better." if side == "below" else "worse.")
    )


@table("paper-learning")
def paper_learning(root: Path) -> str:
    base = root / "reports/paper/learn"
    ev, tr, sh = (read_json(base / f) for f in ("synthetic_eval.json", "train.json", "shard.json"))
    head = (
        f"Paper profile ({sh['objects']} objects, {sh['grasps']:,} grasps; {sh['splits']['train']} train / "
        f"{sh['splits']['val']} val / {sh['splits']['test']} test objects; {tr['epochs']} epochs, best epoch "
        f"{tr['best_epoch']}; training took {tr['seconds'] / 60:.1f} min on the machine that made it), test split "
        f"(`reports/paper/learn/synthetic_eval.{{json,md}}`, figures in `reports/paper/learn/eval/`, the "
        "`objects` protocol's; the other protocols' in `reports/paper/learn/<protocol>/eval/`):"
    )
    return "\n".join([head, "", learning_tables(ev)])


PROTOCOLS = ("objects", "variants", "categories")


@table("paper-protocols")
def paper_protocols(root: Path) -> str:
    """The three protocols on the paper profile: overall and per-task MAP with 95 % intervals beside
    the chance level and the geometric baseline, the test set's novelty, and the goals' verdicts."""
    base = root / "reports/paper/learn"
    found = {
        p: read_json(base / p / "synthetic_eval.json")
        for p in PROTOCOLS
        if (base / p / "synthetic_eval.json").is_file()
    }
    if not found:
        return "No protocol run committed yet (`reports/paper/learn/<protocol>/`)."
    tasks = [t for t in PAPER_TASK if t != "overall"]
    lines = [
        "| protocol | test objects | novelty (IoU median) | overall MAP [95 % CI] | chance | baseline | "
        + " | ".join(f"{t} MAP (baseline)" for t in tasks)
        + " |",
        "|---|---|---|---|---|---|" + "---|" * len(tasks),
    ]
    verdicts = []
    for p, ev in found.items():
        o = ev["task"]["overall"]
        cells = []
        for t in tasks:
            v = ev["task"].get(t)
            cells.append(
                "–"
                if not v or v["MAP"] is None
                else f"{v['MAP']:.3f}{_ci(v.get('ci95', {}).get('MAP'))} ({_f(v['baseline']['MAP'])})"
            )
        lines.append(
            f"| `{p}` | {ev['test']['objects']} | {ev['novelty']['iou_median']:.3f} | "
            f"{o['MAP']:.3f}{_ci(o['ci95']['MAP'])} | {o['chance']['MAP']:.3f} | {_f(o['baseline']['MAP'])} | "
            + " | ".join(cells)
            + " |"
        )
        above = [
            t
            for t in tasks
            if t in ev["task"]
            and ev["task"][t].get("ci95", {}).get("MAP")
            and ev["task"][t]["ci95"]["MAP"][0]
            > max(ev["task"][t]["chance"]["MAP"], ev["task"][t]["baseline"]["MAP"] or 0)
        ]
        present = [t for t in tasks if t in ev["task"] and ev["task"][t]["MAP"] is not None]
        beats = [t for t in present if ev["task"][t]["MAP"] > (ev["task"][t]["baseline"]["MAP"] or 0)]
        if p == "variants":
            ok = o["MAP"] >= 0.9 and len(above) == len(present)
            verdicts.append(
                f"`variants` goal (overall MAP ≥ 0.9, every task's interval above chance and baseline): "
                f"{'met' if ok else 'not met'} — overall MAP {o['MAP']:.3f}; intervals above both on "
                f"{len(above)} of {len(present)} tasks."
            )
        elif p == "categories":
            verdicts.append(
                f"`categories` goal (MAP above the baseline on ≥ 4 of 6 tasks): "
                f"{'met' if len(beats) >= 4 else 'not met'} — above on {len(beats)} of {len(present)} "
                f"tasks present in its test set ({', '.join(beats) or 'none'})."
            )
        else:
            verdicts.append(f"`objects`: MAP above the baseline on {len(beats)} of {len(present)} tasks.")
    pp = base / "perceived" / "synthetic_eval.json"
    if pp.is_file():
        ev = read_json(pp)
        o = ev["task"]["overall"]
        full = found.get("objects", {}).get("task", {}).get("overall")
        drop = None if full is None else full["MAP"] - o["MAP"]
        pc = ev["perceived"]
        verdicts.append(
            f"`perceived` (the `objects` test set, one noisy depth view each, {pc['objects']} objects, "
            f"{pc['candidates_per_object']:.0f} candidates each, reconstruction error "
            f"{pc['surface_error_mm']:.1f} mm): overall MAP {o['MAP']:.3f}{_ci(o['ci95']['MAP'])} against "
            f"chance {o['chance']['MAP']:.3f}"
            + (
                ""
                if drop is None
                else f"; the drop from the full meshes is {drop:.3f} — the goal "
                f"(≤ 0.05) is {'met' if drop <= 0.05 else 'not met'}"
            )
            + "."
        )
    return "\n".join(lines + [""] + [f"- {v}" for v in verdicts])


@table("paper-novelty")
def paper_novelty(root: Path) -> str:
    """Per category, the median nearest-training voxel IoU of the test objects under each protocol
    (the shape-diversity measure; > 0.95: near-copies)."""
    base = root / "reports/paper/learn"
    found = {
        p: read_json(base / p / "synthetic_eval.json")["novelty"]
        for p in ("objects", "variants")
        if (base / p / "synthetic_eval.json").is_file()
    }
    if not found:
        return "No protocol run committed yet (`reports/paper/learn/<protocol>/`)."
    cats = sorted({c for n in found.values() for c in n.get("by_category", {})})

    def cell(v):
        return "–" if v is None else f"**{v:.3f}**" if v > 0.95 else f"{v:.3f}"

    lines = ["| category | " + " | ".join(f"`{p}`" for p in found) + " |", "|---" * (len(found) + 1) + "|"]
    for c in cats:
        lines.append(f"| {c} | " + " | ".join(cell(n.get("by_category", {}).get(c)) for n in found.values()) + " |")
    near = {p: [c for c, v in n.get("by_category", {}).items() if v > 0.95] for p, n in found.items()}
    lines += [
        "",
        "Median nearest-training voxel IoU of each category's test objects (bold: above 0.95, near-copies): "
        + "; ".join(f"`{p}` {', '.join(v) if v else 'none'}" for p, v in near.items())
        + ".",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------ BO

BENCH_NAMES = {
    "ackley2d": "Ackley 2-D [−10,10]",
    "ackley2d_far": "Ackley 2-D [−100,100]",
    "ackley10d": "Ackley 10-D [−10,10]",
    "rastrigin10d": "Rastrigin 10-D [−5,5]",
    "branin_fid50": "Branin, φ at fidelity 0.5 [−5,10]×[0,15]",
    "branin_fid0": "Branin, φ at fidelity 0 [−5,10]×[0,15]",
}
METHOD_NAMES = {
    "random": "random",
    "se": "SE",
    "phi": "k_φ",
    "sum": "k_sum",
    "bak": "BAK",
    "pibo": "πBO",
    "bak_pibo": "BAK+πBO",
}


def _curves(path: Path) -> dict[str, dict[int, tuple[float, float]]]:
    """Per method and trial: (mean best cost, its 95 % half-width) from a benchmark's curve CSV (the upper
    side: the band's lower side is clipped at 0)."""
    out: dict[str, dict[int, tuple[float, float]]] = {}
    with path.open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            mean = float(row["mean"])
            out.setdefault(row["method"], {})[int(row["trial"])] = (mean, float(row["hi"]) - mean)
    return out


def _curve_means(path: Path) -> dict[str, dict[int, float]]:
    return {m: {t: v[0] for t, v in c.items()} for m, c in _curves(path).items()}


def _digits(bench: str) -> int:
    """Decimals for a benchmark's costs: Rastrigin's are large, Branin's regrets small."""
    return 1 if bench.startswith("rastrigin") else 3 if bench.startswith("branin") else 2


def bo_table(root: Path, folder: str) -> str:
    """Mean best cost at trials 20 / 40 / last per benchmark and method, from ``folder``'s summary and CSVs."""
    base = root / folder
    s = read_json(base / "summary.json")
    first = s[next(b for b in BENCH_NAMES if b in s)]
    methods = [m for m in METHOD_NAMES if m in first]
    runs, trials = first["se"]["runs"], first["se"]["trials"]
    marks = [t for t in (20, 40, trials) if t <= trials]
    lines = [
        f"Mean best cost so far over {runs} runs at trial {' / '.join(map(str, marks))} (the optimum is 0); ± is "
        f"the 95 % Student-t half-width at trial {trials}; the lowest of each column in bold "
        f"(`{folder}/summary.json` and the curves' CSV files).",
        "",
        "| benchmark | " + " | ".join(METHOD_NAMES[m] for m in methods) + " |",
        "|---" * (len(methods) + 1) + "|",
    ]
    for b, label in BENCH_NAMES.items():
        if b not in s:
            continue
        means = _curve_means(base / f"{b}.csv")
        nd = _digits(b)
        best = {t: min(means[m][t] for m in methods) for t in marks}
        cells = []
        for m in methods:
            vals = [f"**{means[m][t]:.{nd}f}**" if means[m][t] == best[t] else f"{means[m][t]:.{nd}f}" for t in marks]
            cells.append(" / ".join(vals) + f" ± {s[b][m]['ci95']:.{nd}f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


PAPER_BO = "reports/paper/bo"  # the paper profile's suite, converged engine (bo.engine=converged)
PAPER_BO_FAST = "reports/paper/bo_fast"  # the same suite and seeds with the shortcut engine (bo.engine=fast)


def _pending(root: Path, folder: str) -> str | None:
    """A note in place of a table whose suite has not run yet (the converged paper suite takes hours here)."""
    if (root / folder / "summary.json").is_file():
        return None
    return (
        f"Not run yet (`{folder}/`): the paper profile's suite with the converged engine, "
        "`python stages/bo_bench.py profile=paper …` (above)."
    )


@table("paper-bo")
def paper_bo(root: Path) -> str:
    return _pending(root, PAPER_BO) or bo_table(root, PAPER_BO)


@table("paper-bo-fast")
def paper_bo_fast(root: Path) -> str:
    return bo_table(root, PAPER_BO_FAST)


def _v(a: dict, m: str, t: int, nd: int = 2) -> str:
    """ "0.72 ± 0.08": method m's mean best cost and half-width at trial t."""
    return f"{a[m][t][0]:.{nd}f} ± {a[m][t][1]:.{nd}f}"


def _at(a: dict, methods, t: int, nd: int = 2) -> str:
    """ "k_φ 0.72 ± 0.08, k_sum …" at trial t."""
    return ", ".join(f"{METHOD_NAMES[m]} {_v(a, m, t, nd)}" for m in methods)


PAPER_INFORMED = ("phi", "sum", "bak")
# The paper's Sec. 4.1 claims, each as a rule on a suite's mean curves (a[method][trial] = (mean, half-width)):
# name: (the paper's words, benchmark, rule, the numbers the rule reads)
BO_CLAIMS: dict[str, tuple[str, str, Callable, Callable]] = {
    "2-D: every informed kernel ahead of SE at trial 20": (
        "In 2D, using φ gives a significant advantage to all the informed versions",
        "ackley2d",
        lambda a: all(a[m][20][0] < a["se"][20][0] for m in PAPER_INFORMED),
        lambda a: f"trial 20: {_at(a, PAPER_INFORMED, 20)}; SE {_v(a, 'se', 20)}, random {a['random'][20][0]:.2f}",
    ),
    "2-D far: SE no better than random to trial 40, the informed kernels ahead": (
        "When the low-cost region is small … uninformed BO with SE degrades to random search",
        "ackley2d_far",
        lambda a: (
            a["se"][40][0] >= 0.8 * a["random"][40][0] and all(a[m][40][0] < a["se"][40][0] for m in PAPER_INFORMED)
        ),
        lambda a: (
            f"trial 40: SE {_v(a, 'se', 40, 1)}, random {_v(a, 'random', 40, 1)}; {_at(a, PAPER_INFORMED, 40, 1)}"
        ),
    ),
    "2-D far: an informed kernel near the optimum (< 2) by trial 40": (
        "… while the informed versions get close to the optimum in less than 40 trials",
        "ackley2d_far",
        lambda a: any(a[m][40][0] < 2 for m in PAPER_INFORMED),
        lambda a: (
            f"best informed at trial 40: {min(a[m][40][0] for m in PAPER_INFORMED):.1f}; at trial 100: "
            f"{_at(a, PAPER_INFORMED, 100, 1)}"
        ),
    ),
    "10-D Ackley: k_φ and k_sum stagnate after trial 50 (< 10 % gain) and SE ends below them": (
        "k_φ and k_sum … the improvement stagnates after 50 trials … in 10D even the uninformed SE improves "
        "over k_φ and k_sum after 30 trials",
        "ackley10d",
        lambda a: all(
            a[m][50][0] - a[m][100][0] < 0.1 * a[m][50][0] and a["se"][100][0] < a[m][100][0] for m in ("phi", "sum")
        ),
        lambda a: (
            "trial 50 → 100: "
            + ", ".join(f"{METHOD_NAMES[m]} {a[m][50][0]:.2f} → {a[m][100][0]:.2f}" for m in ("phi", "sum", "se"))
        ),
    ),
    "10-D Ackley: BAK ends below SE, k_φ and k_sum": (
        "k_bak is able to recover and outperform both informed and uninformed kernels",
        "ackley10d",
        lambda a: all(a["bak"][100][0] < a[m][100][0] for m in ("se", "phi", "sum")),
        lambda a: f"trial 100: {_at(a, ['bak', 'se', 'phi', 'sum'], 100)}",
    ),
    "Rastrigin 10-D: every informed kernel ends below SE": (
        "Rastrigin 10D: all informed kernels improve over uninformed SE",
        "rastrigin10d",
        lambda a: all(a[m][100][0] < a["se"][100][0] for m in PAPER_INFORMED),
        lambda a: f"trial 100: {_at(a, PAPER_INFORMED, 100, 1)}; SE {_v(a, 'se', 100, 1)}",
    ),
}


def _apart(a: dict, m: str, other: str, t: int) -> str:
    """Method m against ``other`` at trial t by their 95 % intervals: lower / higher / level."""
    return _level_vs(a[m][t], a[other][t])


# Beyond the paper (#33): where φ informs f but does not determine it (Branin, φ = its multi-fidelity cost at
# s = 0.5 and s = 0; the proxies' quality was declared first: reports/declared/bo_proxies.json).  The question
# is the paper's motivating one: does BAK keep k_φ's gain where φ helps, and avoid its loss where φ misleads?
# Stated before any run on them (commit "Declare the Branin rules ..."); same form as BO_CLAIMS.
def _vs_rule(question: str, bench: str, m: str, other: str, t: int, ok: set[str]) -> tuple:
    """A rule in BO_CLAIMS' form: method m against ``other`` at trial t by the intervals is one of ``ok``."""
    return (
        question,
        bench,
        lambda a: _apart(a, m, other, t) in ok,
        lambda a: f"trial {t}: {_at(a, [m, other], t, 3)}",
    )


AHEAD, NOT_BEHIND, BEHIND = {"lower"}, {"lower", "level"}, {"higher"}  # costs: lower is better
BRANIN_CLAIMS: dict[str, tuple[str, str, Callable, Callable]] = {
    "s = 0.5: k_φ ahead of SE at trial 25 (φ helps)": _vs_rule("does φ help?", "branin_fid50", "phi", "se", 25, AHEAD),
    "s = 0.5: BAK ahead of SE at trial 25 (keeps the gain)": _vs_rule(
        "does BAK keep k_φ's gain?", "branin_fid50", "bak", "se", 25, AHEAD
    ),
    "s = 0.5: BAK not behind k_φ at trial 25": _vs_rule(
        "does BAK keep k_φ's gain?", "branin_fid50", "bak", "phi", 25, NOT_BEHIND
    ),
    "s = 0: k_φ behind SE at trial 100 (φ misleads)": _vs_rule(
        "does φ mislead?", "branin_fid0", "phi", "se", 100, BEHIND
    ),
    "s = 0: BAK not behind SE at trial 100 (avoids k_φ's loss)": _vs_rule(
        "does BAK avoid k_φ's loss?", "branin_fid0", "bak", "se", 100, NOT_BEHIND
    ),
    "s = 0: BAK ahead of k_φ at trial 100": _vs_rule(
        "does BAK avoid k_φ's loss?", "branin_fid0", "bak", "phi", 100, AHEAD
    ),
}


def _suite_curves(root: Path, folder: str) -> dict[str, dict]:
    return {b: _curves(root / folder / f"{b}.csv") for b in BENCH_NAMES if (root / folder / f"{b}.csv").is_file()}


def bo_claims(root: Path, folder: str) -> dict[str, bool]:
    """Which of :data:`BO_CLAIMS` hold on a suite's mean curves; only the rules whose benchmarks it ran."""
    c = _suite_curves(root, folder)
    return {k: bool(rule(c[b])) for k, (_, b, rule, _) in BO_CLAIMS.items() if b in c}


def _claims_table(root: Path, claims: dict, folder: str, other: str | None, label: str) -> list[str]:
    """One row per rule of ``claims`` whose benchmark ``folder`` ran: the rule, its verdict and numbers, and
    (when ``other`` ran it too) the verdict there, marked where it differs."""
    c = _suite_curves(root, folder)
    o = _suite_curves(root, other) if other else {}
    yes = {True: "**holds**", False: "**does not hold**"}
    lines = [
        f"| the question | rule | here | numbers | {label} |" if other else "| the question | rule | here | numbers |",
        "|---|---|---|---|---|" if other else "|---|---|---|---|",
    ]
    for k, (quote, b, rule, numbers) in claims.items():
        if b not in c:
            continue
        row = f'| *"{quote}"* | {k} | {yes[bool(rule(c[b]))]} | {numbers(c[b])} |'
        if other and b in o:
            there = bool(rule(o[b]))
            mark = " — **differs**" if there != bool(rule(c[b])) else ""
            row += f" {yes[there].strip('*')}{mark}: {numbers(o[b])} |"
        elif other:
            row += " not run |"
        lines.append(row)
    return lines


@table("paper-bo-claims")
def paper_bo_claims(root: Path) -> str:
    if _pending(root, PAPER_BO):
        return _pending(root, PAPER_BO)
    c = _suite_curves(root, PAPER_BO)
    lines = [
        f"Each claim as a rule on the mean curves of `{PAPER_BO}/` (converged engine; the rules: "
        "`bakgrasp.pipeline.readme.BO_CLAIMS`; ± the 95 % Student-t half-width at that trial), beside the verdict "
        f"of the same rule on the shortcut engine's run of the same seeds (`{PAPER_BO_FAST}/`):",
        "",
        *_claims_table(root, BO_CLAIMS, PAPER_BO, PAPER_BO_FAST, "shortcut engine (`fast`)"),
    ]
    beyond = [m for m in ("pibo", "bak_pibo") if all(m in a for a in c.values())]
    if beyond:
        lines += [
            "",
            "Beyond the paper, at trial 100: "
            + "; ".join(f"{_bench_label(b)}: {_at(a, beyond + ['se', 'bak'], 100, _digits(b))}" for b, a in c.items())
            + ".",
        ]
    return "\n".join(lines)


@table("paper-bo-claims-fast")
def paper_bo_claims_fast(root: Path) -> str:
    return "\n".join(
        [
            f"The same rules on the mean curves of `{PAPER_BO_FAST}/` (the shortcut engine):",
            "",
            *_claims_table(root, BO_CLAIMS, PAPER_BO_FAST, None, ""),
        ]
    )


def branin_verdict(root: Path) -> dict[str, bool] | None:
    """The Branin question's answer under the converged engine: does BAK keep k_φ's gain where φ helps
    (s = 0.5: ahead of SE and not behind k_φ at trial 25) and avoid its loss where φ misleads (s = 0: not
    behind SE at trial 100)?  None before the suite has run them."""
    c = _suite_curves(root, PAPER_BO)
    if not {"branin_fid50", "branin_fid0"} <= c.keys():
        return None
    r = {k: bool(rule(c[b])) for k, (_, b, rule, _) in BRANIN_CLAIMS.items()}
    return {
        "keeps the gain": r["s = 0.5: BAK ahead of SE at trial 25 (keeps the gain)"]
        and r["s = 0.5: BAK not behind k_φ at trial 25"],
        "avoids the loss": r["s = 0: BAK not behind SE at trial 100 (avoids k_φ's loss)"],
        "phi helps": r["s = 0.5: k_φ ahead of SE at trial 25 (φ helps)"],
        "phi misleads": r["s = 0: k_φ behind SE at trial 100 (φ misleads)"],
    }


@table("bo-branin")
def bo_branin(root: Path) -> str:
    v = branin_verdict(root)
    if v is None:
        return f"Not run yet (`{PAPER_BO}/branin_fid50.csv`, `branin_fid0.csv`)."
    lines = [
        f"The rules (`bakgrasp.pipeline.readme.BRANIN_CLAIMS`, committed before the run) on the mean curves of "
        f"`{PAPER_BO}/` (converged engine, 40 runs; ± the 95 % Student-t half-width), beside the shortcut "
        f"engine's run of the same seeds (`{PAPER_BO_FAST}/`, where it ran them):",
        "",
        *_claims_table(root, BRANIN_CLAIMS, PAPER_BO, PAPER_BO_FAST, "shortcut engine (`fast`)"),
        "",
        f"The answer: φ {'helps' if v['phi helps'] else 'does not help (by the rule)'} at s = 0.5 and "
        f"{'misleads' if v['phi misleads'] else 'does not mislead (by the rule)'} at s = 0; BAK "
        f"{'keeps' if v['keeps the gain'] else 'does not keep'} k_φ's gain and "
        f"{'avoids' if v['avoids the loss'] else 'does not avoid'} its loss.",
    ]
    return "\n".join(lines)


FIDELITY = "reports/paper/bo_fidelity"  # the suite with the GP fitted (and EI optimised) to convergence
FIDELITY_RUNS = {"lbfgs_fit": "L-BFGS fit", "lbfgs_both": "L-BFGS fit + acquisition"}
FIDELITY_BASE = f"{FIDELITY}/adam"  # the shortcut engine, same runs (the 40-run suite's first ones)


def _level_vs(a: tuple[float, float], b: tuple[float, float]) -> str:
    """a against b by their 95 % intervals: lower / higher / level (overlapping)."""
    if a[0] + a[1] < b[0] - b[1]:
        return "lower"
    if a[0] - a[1] > b[0] + b[1]:
        return "higher"
    return "level"


def _bench_label(b: str) -> str:
    return BENCH_NAMES[b].split(" [")[0] + (" far" if b.endswith("far") else "")


@table("paper-bo-lbfgs")
def paper_bo_lbfgs(root: Path) -> str:
    """The engine-fidelity rerun: the suite with the convergence options against the shortcut
    engine on the same runs, and which claim rules hold under each."""
    runs = {k: f"{FIDELITY}/{k}" for k in FIDELITY_RUNS if (root / FIDELITY / k / "summary.json").is_file()}
    if not runs or not (root / FIDELITY_BASE / "summary.json").is_file():
        return f"Not run yet (`{FIDELITY}/<adam|{'|'.join(FIDELITY_RUNS)}>/`)."
    yes = {True: "holds", False: "does not hold"}
    full = bo_claims(root, PAPER_BO_FAST)
    base = bo_claims(root, FIDELITY_BASE)
    alt = {k: bo_claims(root, f) for k, f in runs.items()}
    n = read_json(root / FIDELITY_BASE / "summary.json")["source"]["runs"]
    lines = [
        f"Shortcut engine (`fast`), the same {n} runs (the first {n} of its 40-run suite):",
        "",
        bo_table(root, FIDELITY_BASE),
        "",
    ]
    for k, f in runs.items():
        lines += [f"{FIDELITY_RUNS[k]}:", "", bo_table(root, f), ""]
    lines += [
        f"| claim rule | fast, 40 runs | fast, {n} runs | " + " | ".join(FIDELITY_RUNS[k] for k in runs) + " |",
        "|---|---|---|" + "---|" * len(runs),
    ]
    for rule in full:
        cells = [
            yes[alt[k][rule]] + (" **(changes)**" if alt[k][rule] != base[rule] else "")
            if rule in alt[k]
            else "not run"
            for k in runs
        ]
        lines.append(f"| {rule} | {yes[full[rule]]} | {yes[base[rule]]} | " + " | ".join(cells) + " |")
    d = _suite_curves(root, FIDELITY_BASE)
    for k, f in runs.items():
        changed = [r for r in alt[k] if alt[k][r] != base[r]]
        c = _suite_curves(root, f)
        cells = [(b, m, c[b][m][100], d[b][m][100]) for b in c for m in c[b] if m in d.get(b, {}) and m != "random"]
        apart = [
            f"{_bench_label(b)} {METHOD_NAMES[m]} {x[0]:.2f} ± {x[1]:.2f} vs {y[0]:.2f} ± {y[1]:.2f}"
            for b, m, x, y in cells
            if _level_vs(x, y) != "level"
        ]
        secs = read_json(root / f / "summary.json").get("seconds")
        lines += [
            "",
            f"**{FIDELITY_RUNS[k]}** ({', '.join(_bench_label(b) for b in c)}): "
            + (
                f"{len(changed)} of {len(alt[k])} claim rules change against the same runs' shortcut engine: "
                + "; ".join(
                    f"*{r}* — here {BO_CLAIMS[r][3](c[BO_CLAIMS[r][1]])}, fast {BO_CLAIMS[r][3](d[BO_CLAIMS[r][1]])}"
                    for r in changed
                )
                + "."
                if changed
                else f"none of the {len(alt[k])} claim rules it can judge changes against the same runs' "
                "shortcut engine."
            )
            + " Final means (trial 100) apart from the shortcut engine's by their 95 % intervals: "
            + ("; ".join(apart) if apart else "none")
            + f" (of {len(cells)} benchmark × GP-method cells)."
            + (f" The run took {secs / 60:.0f} min here (`seconds` in its summary)." if secs else ""),
        ]
    return "\n".join(lines)


PHI_METHODS = ("se", "phi", "sum", "bak", "pibo", "bak_pibo")


ENGINE_CHECK = "reports/paper/bo_engine_check.json"
BO_PROFILE = "reports/benchmarks/bo_profile.json"


@table("bo-profile")
def bo_profile(root: Path) -> str:
    """Where the converged engine's time goes, per trial, with each L-BFGS-B driver (the profile benchmark)."""
    if not (root / BO_PROFILE).is_file():
        return f"Not run yet (`{BO_PROFILE}`: `python scripts/bench.py bo_profile`)."
    d = read_json(root / BO_PROFILE)
    lines = [
        f"{d['bench']}, {d['runs']} runs × {d['methods']} methods, {d['trials']} trials, seconds per trial "
        f"(`{BO_PROFILE}`, {d['machine']['cpu']}, {d['machine']['date']}):",
        "",
        "| L-BFGS-B driver | per trial | GP fit | its evaluations | acquisition | its evaluations |",
        "|---|---|---|---|---|---|",
    ]
    for k, v in d["drivers"].items():
        lines.append(
            f"| {'BoTorch `fmin_l_bfgs_b_batched`' if k == 'botorch' else 'bakgrasp `minimize_batched`'} | "
            f"{v['seconds_per_trial']:.2f} | {v['fit_s']:.2f} | {v['fit_evals']:.0f} in {v['fit_evals_s']:.2f} | "
            f"{v['acq_s']:.2f} | {v['acq_evals']:.0f} in {v['acq_evals_s']:.2f} |"
        )
    ops = ", ".join(f"`{o['op']}` {o['self_cpu_s']:.2f} s ({o['calls']:,} calls)" for o in d["top_ops"][:5])
    lines += [
        "",
        f"Same result with both drivers: {d['same_result']}; {d['speedup']:.2f}× faster per trial. The time left "
        "is in the evaluations (their count is set by the slowest of the members × starts) and in the engine "
        f"outside the optimisers; `torch.profiler` over a 3-trial run, most self CPU time: {ops}.",
    ]
    return "\n".join(lines)


@table("bo-engine-check")
def bo_engine_check(root: Path) -> str:
    """The converged engine against the per-run BoTorch loop: regret at trials 25/50/100, the declared rule."""
    if not (root / ENGINE_CHECK).is_file():
        return f"Not run yet (`{ENGINE_CHECK}`: `python scripts/bo_engine_check.py`)."
    d = read_json(root / ENGINE_CHECK)

    def ci(v: list[float], nd: int) -> str:
        return f"{v[0]:.{nd}f} [{v[1]:.{nd}f}, {v[2]:.{nd}f}]"

    lines = [
        f"`{METHOD_NAMES[d['method']]}`, {d['runs']} runs × {d['trials']} trials per benchmark, mean regret [95 % "
        "Student-t interval] of the converged engine (all runs in one batch) and of the per-run BoTorch loop at the "
        f"same settings (`{ENGINE_CHECK}`):",
        "",
        "| benchmark | trial | converged engine | per-run loop | engine's mean inside the loop's interval | Welch p |",
        "|---|---|---|---|---|---|",
    ]
    for b, rows in d["benchmarks"].items():
        for t, v in rows.items():
            nd = _digits(b)
            lines.append(
                f"| {_bench_label(b)} | {t} | {ci(v['converged'], nd)} | {ci(v['loop'], nd)} | "
                f"{'yes' if v['inside'] else '**no**'} | {v['welch_p']:.2f} |"
            )
    lines += [
        "",
        f"The rule (stated in `scripts/bo_engine_check.py` before the run): {d['rule']} — "
        f"**{'holds' if d['goal_holds'] else 'does not hold'}**. Made by `{d['provenance']['command']}` at commit "
        f"{d['provenance']['commit'][:7]}.",
    ]
    return "\n".join(lines)


@table("phi-study")
def phi_study(root: Path) -> str:
    return _pending(root, PAPER_BO) or phi_study_table(root, PAPER_BO)


@table("phi-study-fast")
def phi_study_fast(root: Path) -> str:
    return phi_study_table(root, PAPER_BO_FAST)


def phi_study_table(root: Path, folder: str) -> str:
    """The φ study of ``folder``'s suite: final costs per φ variant, and each method's worst φ against SE."""
    s = read_json(root / folder / "summary.json")["phi_study"]
    first = next(iter(s.values()))["exact"]
    methods = [m for m in PHI_METHODS if m in first]
    m0 = first[methods[0]]
    lines = [
        f"Final mean best cost (trial {m0['trials']}, {m0['runs']} runs, ± the 95 % Student-t half-width) with "
        "degraded warpings (definitions in [docs/bo.md](docs/bo.md)); SE does not use φ, so its column is the "
        f"same in every row (`{folder}/summary.json`, `phi_study`).",
        "",
        "| benchmark, φ | " + " | ".join(METHOD_NAMES[m] for m in methods) + " |",
        "|---" * (len(methods) + 1) + "|",
    ]
    for b, variants in s.items():
        for v, rows in variants.items():
            label = BENCH_NAMES[b].split(" [")[0]
            lines.append(
                f"| {label}, {v} | "
                + " | ".join(f"{rows[m]['final_mean']:.2f} ± {rows[m]['ci95']:.2f}" for m in methods)
                + " |"
            )
    lines += [
        "",
        'Against SE by the 95 % intervals (lower cost is better; "collapses" = more than twice SE\'s final cost):',
        "",
        "| method | " + " | ".join(f"{BENCH_NAMES[b].split(' [')[0]}, worst φ" for b in s) + " |",
        "|---" * (len(s) + 1) + "|",
    ]
    for m in methods[1:]:
        cells = []
        for variants in s.values():
            se = (variants["exact"]["se"]["final_mean"], variants["exact"]["se"]["ci95"])
            worst = max(variants, key=lambda v: variants[v][m]["final_mean"])
            x = (variants[worst][m]["final_mean"], variants[worst][m]["ci95"])
            rel = _level_vs(x, se)
            say = {"lower": "better than SE", "higher": "worse than SE", "level": "level with SE"}[rel]
            cells.append(
                f"{worst}: {x[0]:.2f} vs {se[0]:.2f} — {say}" + (", **collapses**" if x[0] > 2 * se[0] else "")
            )
        lines.append(f"| {METHOD_NAMES[m]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------ emulation

STUDY = "reports/paper/emulate_study"
STUDY_FIRST = f"{STUDY}/first"  # the first study (report draws 1000-1011), kept when its rerun landed
STUDY_METHODS = {
    "topk": "top-10",
    "random": "random",
    "se": "BO `se`",
    "phi": "BO `phi`",
    "bak": "BO-BAK",
    "pibo": "πBO",
    "bak_pibo": "BAK + πBO",
}
# the development choices: each candidate's dev-draw folder and the methods it is judged by
DEV_CHOICES = {"lengthscale": ({"0.05": "ls005", "0.1": "default", "0.2": "ls02"}, ("se", "phi", "bak"))}


def _diff(v: dict | None) -> str:
    if not v:
        return "–"
    ci = v.get("ci95")
    return (f"{100 * v['diff']:+.1f} [{100 * ci[0]:+.0f}, {100 * ci[1]:+.0f}]" if ci else f"{100 * v['diff']:+.1f}") + (
        f", p = {v['p']:.3g}" if "p" in v else ""
    )


def dev_choice(root: Path, key: str) -> tuple[str, dict[str, float]]:
    """(the chosen candidate, each candidate's mean dev success over the methods it concerns); ties keep the
    first-listed candidate that ties with the default, i.e. no change without a gain."""
    cands, methods = DEV_CHOICES[key]
    score = {}
    for label, folder in cands.items():
        f = root / STUDY / "dev" / folder / "emulate.json"  # the unrounded rates (summary.json: 4 digits)
        if f.is_file():
            ms = read_json(f)["success_rate"]
            score[label] = round(float(np.mean([ms[m] for m in methods if m in ms])), 9)
    default = next(label for label, folder in cands.items() if folder == "default")
    best = max(score.values()) if score else 0.0
    chosen = default if score.get(default) == best else next(k for k, v in score.items() if v == best)
    return chosen, score


@table("emulate-dev")
def emulate_dev(root: Path) -> str:
    """The development choices of the emulation study, made on the dev draws only."""
    if not (root / STUDY / "dev" / "default" / "summary.json").is_file():
        return "No development run committed yet (`reports/paper/emulate_study/dev/`)."
    d = read_json(root / STUDY / "dev" / "default" / "summary.json")
    lines = [
        f"Development draws {d['draws'][0]}–{d['draws'][-1]} ({d['units']} units, {d['runs']} run each): "
        "mean success within 10 trials of the methods each choice concerns.",
        "",
        "| choice | candidates: mean dev success | chosen |",
        "|---|---|---|",
    ]
    for key, (_, methods) in DEV_CHOICES.items():
        chosen, score = dev_choice(root, key)
        cells = ", ".join(f"{k}: {100 * v:.2f} %" for k, v in score.items())
        lines.append(f"| {key} ({', '.join(methods)}) | {cells} | {chosen} |")
    return "\n".join(lines)


def study_pair_level(s: dict) -> list[str]:
    """A study judged at the pair level: per method success with the two-stage bootstrap interval, the
    paired differences with their sign-flip p (Holm across the secondary comparisons; the primary one
    unadjusted), and the verdict read from the pre-registered primary test alone."""
    pl, pr = s["pair_level"], s["primary"]
    lines = [
        f"Report draws {s['draws'][0]}–{s['draws'][-1]} (`emulate.study.report_seeds`, sized before the run) × "
        f"{len(s['pairs'])} pairs = {s['units']} units, {s['runs']} runs per method each, {s['trials']} trials; "
        f"EOD objects: {s['eod']} variants; object re-placed before every execution. Intervals: two-stage "
        f"bootstrap over the {pl['pairs']} pairs and their units; p: pair-level sign-flip test.",
        "",
        "| method | success within the trials [95 % CI] | vs top-10: diff (points) [CI], p | vs random: diff [CI], p |",
        "|---|---|---|---|",
    ]
    for m, label in STUDY_METHODS.items():
        v = pl["methods"].get(m)
        if v is None:
            continue
        vt = dict(v.get("vs_topk") or {})
        if vt.get("primary"):
            vt["p"] = pr["p"]  # the primary comparison: its own, unadjusted test
        mark = " (primary)" if vt.get("primary") else ""
        lines.append(
            f"| {label} | {_pct(v['success'])}{_ci(v['ci95'], pct=True)} | {_diff(vt or None)}{mark} | "
            f"{_diff(v.get('vs_random'))} |"
        )
    lines += [
        "",
        f"**Primary (pre-registered)**: {pr['hypothesis']}: {100 * pr['diff']:+.1f} points "
        f"[{100 * pr['ci95'][0]:+.1f}, {100 * pr['ci95'][1]:+.1f}], p = {pr['p']:.3g} at α = {pr['alpha']}: "
        f"**{pr['verdict']}**. The other comparisons are secondary (Holm-adjusted among themselves).",
    ]
    return lines


@table("study-outcomes")
def study_outcomes(root: Path) -> str:
    """The study's secondary outcomes (``python -m bakgrasp.pipeline.emulate_outcomes``, from units.csv)."""
    rel = f"{STUDY}/outcomes.json"
    if not (root / rel).is_file():
        return f"Not run yet (`{rel}`: the secondary outcomes of a study with a committed units.csv)."
    o = read_json(root / rel)
    lines = [
        f"{o['units']} units, {o['pairs']} pairs (`{rel}`, from `{o['source']}`; figure `{STUDY}/survival.png`): "
        "secondary outcomes, pair-level; p: sign-flip over the pairs, Holm-adjusted across the methods of one "
        "outcome.",
        "",
        f"| method | mean trials to a Success (none: {o['trials'] + 1}) [95 % CI] | vs top-10, p | "
        "mean best score [95 % CI] | vs top-10, p |",
        "|---|---|---|---|---|",
    ]
    for m, label in STUDY_METHODS.items():
        t, b = o["trials_to_success"].get(m), o["best_score"].get(m)
        if t is None:
            continue
        lines.append(
            f"| {label} | {t['mean']:.2f} [{t['ci95'][0]:.2f}, {t['ci95'][1]:.2f}] | {_vs_topk(t)} | "
            f"{b['mean']:.2f} [{b['ci95'][0]:.2f}, {b['ci95'][1]:.2f}] | {_vs_topk(b)} |"
        )
    return "\n".join(lines)


def _vs_topk(v: dict) -> str:
    d = v.get("vs_topk")
    return f"{d['diff']:+.2f} [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}], p = {d['p']:.3g}" if d else "–"


@table("emulate-study")
def emulate_study(root: Path) -> str:
    """The emulation study's rerun on its pre-registered report draws (#31), judged by its primary test;
    then the quick profile's run."""
    f = root / STUDY / "summary.json"
    if not f.is_file():
        return f"No report run committed yet (`{STUDY}/summary.json`)."
    s = read_json(f)
    lines = study_pair_level(s) if "primary" in s and "pair_level" in s else study_unit_level(s)
    q = root / "reports/emulate/summary.json"
    if q.is_file():
        qs = read_json(q)
        lines += [
            "",
            f"Quick profile (`make repro`: quick network, report draw {qs['draws']}, {len(qs['pairs'])} pairs × "
            f"{qs['runs']} runs; `reports/emulate/summary.json`): "
            + ", ".join(
                f"{STUDY_METHODS[m]} {_pct(v['success'])}" for m, v in qs["methods"].items() if m in STUDY_METHODS
            )
            + ".",
        ]
    return "\n".join(lines)


@table("emulate-study-first")
def emulate_study_first(root: Path) -> str:
    """The first study (report draws 1000-1011, before #31's fixes): unit-level intervals, Holm-adjusted
    signed-rank tests, no primary hypothesis."""
    f = root / STUDY_FIRST / "summary.json"
    if not f.is_file():
        return f"Not committed (`{STUDY_FIRST}/summary.json`)."
    return "\n".join(study_unit_level(read_json(f)))


def study_unit_level(s: dict) -> list[str]:
    """A study judged at the unit level (the first study's design): per method success, trials to success,
    the paired comparisons with top-10 and random search and the goal's reading."""
    which = (
        "Report draws {0}–{1} (`emulate.study.report_seeds`, never used for a choice)"
        if s["seeds"] == "report"
        else "Development draws {0}–{1} (`emulate.study.dev_seeds`)"
    ).format(s["draws"][0], s["draws"][-1])
    lines = [
        f"{which} × {len(s['pairs'])} pairs = {s['units']} units, {s['runs']} run{'s' if s['runs'] != 1 else ''} "
        "per method each, "
        f"{s['trials']} trials; EOD objects: {s['eod']} variants; object re-placed before every execution "
        f"(σ {1000 * s['placement']['xy']:.0f} mm, {s['placement']['yaw']:.0f}°).",
        "",
        "| method | success [95 % CI] | mean trial of the first success | vs top-10: diff (points) [CI], p | "
        "vs random: diff [CI], p |",
        "|---|---|---|---|---|",
    ]
    for m, label in STUDY_METHODS.items():
        v = s["methods"].get(m)
        if v is None:
            continue
        lines.append(
            f"| {label} | {_pct(v['success'])}{_ci(v['success_ci95'], pct=True)} | "
            f"{_f(v['trials_to_success'], 1)} | "
            f"{_diff(v.get('vs_topk'))} | {_diff(v.get('vs_random'))} |"
        )
    tf = s.get("topk_fails", {})
    if tf.get("units"):
        lines += [
            "",
            f"On the {tf['units']} units where top-10 never succeeds (selected on top-10's outcome: "
            "descriptive): "
            + ", ".join(
                f"{STUDY_METHODS[m]} {_pct(tf[m]['success'])}" for m in STUDY_METHODS if m in tf and m != "topk"
            )
            + ".",
        ]
    pw = s["power"]
    if pw.get("detectable_at_80") is not None:
        lines += [
            "",
            f"Power: the design detects a difference of {100 * pw['detectable_at_80']:.1f} points in "
            "per-unit success rate with 80 % probability (α = 0.05, paired; the largest over the "
            "comparisons above). p: Wilcoxon signed-rank on per-unit success rates, Holm-adjusted over "
            "the methods of each column; intervals: bootstrap over units.",
        ]
    bo = {m: v for m, v in s["methods"].items() if m not in ("topk", "random")}
    wins = [
        m
        for m, v in bo.items()
        if (v.get("vs_topk") or {}).get("ci95")
        and v["vs_topk"]["ci95"][0] > 0
        and not ((v.get("vs_random") or {}).get("ci95") and v["vs_random"]["ci95"][1] < 0)
    ]
    if wins:
        best = max(wins, key=lambda m: bo[m]["success"])
        lines += [
            "",
            f"**Goal met**: {', '.join(STUDY_METHODS[m] for m in wins)} beat top-10 with the paired "
            "interval above zero and are not worse than random search (interval not below zero). For a "
            f"robot like this one: {STUDY_METHODS[best]}.",
        ]
    elif bo:
        top = max(bo, key=lambda m: bo[m]["success"])
        d = bo[top].get("vs_topk") or {}

        def ci(m: str, ref: str) -> list | None:
            return (s["methods"].get(m, {}).get(f"vs_{ref}") or {}).get("ci95")

        rnd = s["methods"].get("random", {})
        rnd_above = bool(ci("random", "topk")) and ci("random", "topk")[0] > 0
        worse = [m for m in bo if ci(m, "random") and ci(m, "random")[1] < 0]
        level = [m for m in bo if ci(m, "random") and ci(m, "random")[0] <= 0 <= ci(m, "random")[1]]
        lines += [
            "",
            "**Goal not met**: no BO variant beats top-10 with a paired interval above zero (closest: "
            f"{STUDY_METHODS[top]}, {_diff(d)}; the design detects "
            f"{100 * (pw.get('detectable_at_80') or float('nan')):.1f} points with 80 % power)."
            + (
                f" Random search over the CNN's ζ̂ > 0.5 candidates is above top-10 by its interval "
                f"({_diff(rnd.get('vs_topk')).replace(', p =', '; signed-rank p =')} after Holm's adjustment)"
                if rnd_above
                else ""
            )
            + (
                f"; worse than random search by their intervals: {', '.join(STUDY_METHODS[m] for m in worse)}"
                if worse
                else ""
            )
            + "."
            + " For a robot like this one, with objects like these: "
            + (
                "the CNN's candidates tried in random order"
                if rnd_above or rnd.get("success", 0) >= max(v["success"] for v in bo.values())
                else "the CNN's top-10 ranking"
            )
            + (
                f" — {', '.join(STUDY_METHODS[m] for m in level)} are level with it (intervals vs random "
                "search include zero)"
                if level
                else ""
            )
            + (f"; not {', '.join(STUDY_METHODS[m] for m in worse)}" if worse else "")
            + ".",
        ]
    nov = s.get("eod_novelty", {})
    if nov:
        lines += [
            "",
            "The EOD instances' nearest-training voxel IoU (median over draws): "
            + ", ".join(f"{k} {v['median']:.2f}" for k, v in nov.items())
            + ".",
        ]
    return lines


DIAL_NAMES = {
    "truth.friction": "object friction μ ~ U(range)",
    "truth.com_shift": "CoM shift towards the heavy part",
    "truth.mass_scale": "mass scale",
    "camera.noise_scale": "depth-noise scale",
}


def _level(v) -> str:
    if isinstance(v, (list, tuple)):
        return f"{v[0]:g}" if v[0] == v[1] else f"{v[0]:g}–{v[1]:g}"
    return f"{v:g}"


@table("emulate-map")
def emulate_map(root: Path) -> str:
    """The sensitivity map over the hidden-truth dials: per cell top-10's success and each
    method's paired difference with it."""
    f = root / STUDY / "map.json"
    if not f.is_file():
        return "Not run yet (`reports/paper/emulate_study/map.json`)."
    m = read_json(f)
    others = [x for x in ("bak", "pibo", "se", "random", "phi", "bak_pibo") if x in m["methods"]]
    lines = [
        f"Report draw{'s' if len(m['draws']) > 1 else ''} {', '.join(map(str, m['draws']))} × {len(m['pairs'])} "
        f"pairs per cell, {m['runs']} run per method; each cell: top-10's success within 10 trials, then each "
        "method's paired difference from it in points (* where the unit-bootstrap 95 % interval excludes 0).",
        "",
    ]
    wins, losses = [], []
    for sl in m["slices"]:
        xs, ys = sl["x_levels"], sl["y_levels"]
        lines += [
            f"{DIAL_NAMES.get(sl['y'], sl['y'])} (rows) × {DIAL_NAMES.get(sl['x'], sl['x'])} (columns):",
            "",
            "| | " + " | ".join(_level(x) for x in xs) + " |",
            "|---" * (len(xs) + 1) + "|",
        ]
        grid = {(c["ix"], c["iy"]): c for c in sl["cells"]}
        for iy, y in enumerate(ys):
            row = []
            for ix in range(len(xs)):
                c = grid[(ix, iy)]
                st = c.get("stats", {})
                parts = [f"top-10 {100 * c['success']['topk']:.0f} %"]
                for x in others:
                    v = (st.get(x) or {}).get("vs_topk") or {}
                    if "diff" not in v:
                        continue
                    ci = v.get("ci95") or [0, 0]
                    star = "*" if ci[0] > 0 or ci[1] < 0 else ""
                    parts.append(f"{STUDY_METHODS[x]} {100 * v['diff']:+.0f}{star}")
                    where = f"{_level(xs[ix])} × {_level(y)} ({sl['x'].split('.')[-1]} × {sl['y'].split('.')[-1]})"
                    (wins if ci[0] > 0 else losses if ci[1] < 0 else []).append(f"{STUDY_METHODS[x]} at {where}")
                row.append("; ".join(parts))
            lines.append(f"| **{_level(y)}** | " + " | ".join(row) + " |")
        lines.append("")
    halves = [
        100 * (v["vs_topk"]["ci95"][1] - v["vs_topk"]["ci95"][0]) / 2
        for sl in m["slices"]
        for c in sl["cells"]
        for v in c.get("stats", {}).values()
        if (v.get("vs_topk") or {}).get("ci95")
    ]
    lines.append(
        "Above top-10 by its interval: "
        + (", ".join(wins) if wins else "no method in any cell")
        + ". Below: "
        + (", ".join(losses) if losses else "none")
        + "."
        + (
            f" The intervals' median half-width is {np.median(halves):.0f} points: a cell resolves only "
            "large differences."
            if halves
            else ""
        )
    )
    return "\n".join(lines)


@table("standoff")
def standoff(root: Path) -> str:
    rep = read_json(root / STUDY / "emulate.json")
    lines = ["| standoff d | executed | No lift | Lift failed | Wrong grasp | Success |", "|---|---|---|---|---|---|"]
    for b in rep["by_standoff"]:
        lo, hi = b["d_cm"]
        lines.append(
            f"| {lo:.0f}–{hi:.0f} cm | {b['executed']} | {_pct(b['no_lift'])} | {_pct(b['lift_failed'])} | "
            f"{_pct(b['wrong_grasp'])} | {_pct(b['success'])} |"
        )
    return "\n".join(lines)


@table("standoff-by-object")
def standoff_by_object(root: Path) -> str:
    """The same per EOD object: which objects the bins hold, and each one's Success / Lift failed there."""
    rel = f"{STUDY}/emulate.json"
    per = read_json(root / rel).get("by_standoff_by_object")
    if not per:
        return f"Not made by this run (`{rel}` has no `by_standoff_by_object`)."
    bins = [f"{lo:.0f}–{hi:.0f} cm" for lo, hi in (b["d_cm"] for b in next(iter(per.values())))]
    lines = [
        f"Per object (`{rel}`, `by_standoff_by_object`), in each standoff bin: executed grasps · Success · "
        "Lift failed (– where none was executed):",
        "",
        "| object | " + " | ".join(bins) + " |",
        "|---|" + "---|" * len(bins),
    ]
    for obj, rows in per.items():
        cells = [
            f"{b['executed']} · {_pct(b['success'])} · {_pct(b['lift_failed'])}" if b["executed"] else "–" for b in rows
        ]
        lines.append(f"| {obj} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ladder_table(root: Path, rel: str) -> str:
    """The agreement ladder (``python -m bakgrasp.pipeline.emulate_fidelity``): per rung success, the network's
    first and last rank bins, the unit-clustered rank trend, agreement with the rung before, the leading
    failure; and the rung where the rank paradox appears (the declared rule)."""
    f = root / rel
    if not f.is_file():
        return f"Not run yet (`{rel}`)."
    m = read_json(f)
    lines = [
        f"Dev draw{'s' if len(m['draws']) > 1 else ''} {', '.join(map(str, m['draws']))}, {m['units']} units "
        f"({len(m['pairs'])} pairs), {m['candidates']} candidates ({m['candidates_per_unit']} per unit, the same "
        f"number from each of {m['bins']} rank bins of the ξ̂2 ranking); success = score 4, Wilson 95 % intervals; "
        "rank trend = logistic slope of success on the rank's fraction of the pool (0: the network's first "
        "choice), unit-clustered 95 % interval; chance level: the rung's own overall success.",
        "",
        "| rung | adds | success | first rank bin | last rank bin | rank trend | by standoff: "
        + " / ".join(next(iter(m["rungs"].values()))["by_standoff"])
        + " | approach stopped short / pushed the object (> 1 mm) | vs the rung before: same success, κ, "
        "gained / lost | leading failure |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g, r in m["rungs"].items():
        ends = r["by_rank_bin"][0], r["by_rank_bin"][-1]
        t, v = r["rank_trend"], r.get("vs_previous")
        fails = [(k, n) for k, n in r["reasons"].items() if not k.startswith("success")]
        agree = (
            "–" if v is None else (f"{_pct(v['same_success'])}, κ {_f(v['kappa'], 2)}, +{v['gained']} / −{v['lost']}")
        )
        lines.append(
            f"| {g} | {r['adds']} | {_pct(r['success'])}{_ci(r['ci'], True)} | "
            + " | ".join("–" if b["success"] is None else f"{_pct(b['success'])}{_ci(b['ci'], True)}" for b in ends)
            + f" | {_f(t['slope'], 2)}{_ci(t['ci'])} | "
            + " / ".join("–" if b["success"] is None else _pct(b["success"]) for b in r["by_standoff"].values())
            + f" | {_approach(r.get('approach'))} | {agree} | "
            + (f"{fails[0][0]} ({fails[0][1]})" if fails else "–")
            + " |"
        )
    lines += ["", f"The rank paradox appears at: **{m['paradox_rung'] or 'no rung'}** ({m['rule']})."]
    return "\n".join(lines)


def _approach(a: dict | None) -> str:
    return "–" if a is None else f"{a['stopped_short']} / {a['pushed']}"


@table("ladder-quick")
def ladder_quick(root: Path) -> str:
    return ladder_table(root, "reports/emulate_fidelity/ladder.json")


LADDER_STEPS = (  # the quick ladder after each artefact fix of #31 item 2, in order (report, what changed)
    ("reports/emulate_fidelity/ladder_unguarded.json", "before (V-HACD hulls, no guard)"),
    ("reports/emulate_fidelity/ladder_guard_vhacd.json", "+ guarded approach"),
    ("reports/emulate_fidelity/ladder_guard_coacd.json", "+ contact shapes on the mesh (CoACD)"),
    ("reports/emulate_fidelity/ladder.json", "+ coupled fingers, the paper's No lift / Lift failed"),
    ("reports/emulate_fidelity/ladder_guard_off.json", "the same without the guard"),
)


@table("ladder-steps")
def ladder_steps(root: Path) -> str:
    """Per rung: success [Wilson 95 %] and success at 0–1 cm standoff after each fix (:data:`LADDER_STEPS`)."""
    reps = [(read_json(root / rel), what) for rel, what in LADDER_STEPS if (root / rel).is_file()]
    if not reps:
        return "Not run yet."
    lines = [
        "The quick ladder (dev draw 100) after each fix: success [Wilson 95 %] · at 0–1 cm standoff; "
        "candidates per ladder: " + ", ".join(f"{m['candidates']}" for m, _ in reps) + " (the candidates change "
        "with the contact shapes: the object settles on the table on them before the camera sees it).",
        "",
        "| rung | " + " | ".join(w for _, w in reps) + " |",
        "|---|" + "---|" * len(reps),
    ]
    for g in next(iter(reps))[0]["rungs"]:
        cells = []
        for m, _ in reps:
            r = m["rungs"][g]
            low = next(iter(r["by_standoff"].values()))
            cells.append(f"{_pct(r['success'])}{_ci(r['ci'], True)} · {_pct(low['success'])}")
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@table("decomposition")
def decomposition(root: Path) -> str:
    """The true objects' contact shapes against their meshes (``scripts/decomposition_fidelity.py``)."""
    rel = "reports/emulate_fidelity/decomposition.json"
    if not (root / rel).is_file():
        return f"Not run yet (`{rel}`: `python scripts/decomposition_fidelity.py`)."
    m = read_json(root / rel)
    lines = [
        f"`{rel}`: the share of each decomposition's surface more than 1 mm outside the mesh, its 90th "
        f"percentile excess and its volume over the mesh's; rule: {m['rule']}.",
        "",
        "| object | CoACD (the cell's) pieces | > 1 mm | p90 | volume "
        "| V-HACD (before) pieces | > 1 mm | p90 | volume |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in m["objects"]:
        cells = [
            f"{e['pieces']} | {_pct(e['outside_over_1mm'])} | {1000 * e['outside_p90_m']:.1f} mm | "
            f"{e['volume_ratio']:.2f}"
            for e in (r["coacd"], r["vhacd"])
        ]
        lines.append(f"| {r['object']} | " + " | ".join(cells) + " |")
    sm = m["summary"]
    lines += [
        "",
        f"On the mesh: CoACD {sm['coacd']['on_mesh']} of {sm['coacd']['of']} objects, V-HACD "
        f"{sm['vhacd']['on_mesh']} of {sm['vhacd']['of']}; CoACD at most {sm['coacd']['seconds_max']:.0f} s per "
        "object (once: cached by mesh content).",
    ]
    return "\n".join(lines)


@table("ladder-start")
def ladder_start(root: Path) -> str:
    """The ladder's first step, looked into (``scripts/ladder_start_contacts.py``)."""
    f = root / "reports/emulate_fidelity/start_contacts.json"
    if not f.is_file():
        return (
            "Not run yet (`reports/emulate_fidelity/start_contacts.json`: `python scripts/ladder_start_contacts.py`)."
        )
    g = read_json(f)["groups"]
    lines = [
        "The dataset's successes, the gripper held open at their palm pose before closing "
        "(`reports/emulate_fidelity/start_contacts.json`, medians):",
        "",
        "| standoff, gripper rung's outcome | candidates | start penetration | pushed in 0.25 s | pushed > 1 mm |",
        "|---|---|---|---|---|",
    ]
    for k, v in g.items():
        lines.append(
            f"| {k} | {v['n']} | {v['penetration_mm_median']:.1f} mm | {v['pushed_mm_median']:.1f} mm | "
            f"{v['pushed_over_1mm']} of {v['n']} |"
        )
    return "\n".join(lines)


@table("calibration-run1")
def calibration_run1(root: Path) -> str:
    """The first calibration run, with the strict lift test (kept beside the rerun)."""
    return calibration_block(root, "reports/paper/emulate_fidelity/calibration_run1.json")


@table("calibration-run2")
def calibration_run2(root: Path) -> str:
    """The first declaration rerun with the paper's scoring (kept beside the second declaration's run)."""
    return calibration_block(root, "reports/paper/emulate_fidelity/calibration_run2.json")


@table("calibration")
def calibration(root: Path) -> str:
    """The cell against the paper's Table 3 (``python -m bakgrasp.pipeline.emulate_calibration``)."""
    return calibration_block(root, "reports/paper/emulate_fidelity/calibration.json")


def calibration_block(root: Path, rel: str) -> str:
    if not (root / rel).is_file():
        return f"Not run yet (`{rel}`)."
    m = read_json(root / rel)
    fit, ch, g = m["fit"], m["check"], m["goals"]
    point = ", ".join(f"`{k}` = {v}" for k, v in fit["chosen"].items())
    lines = [
        f"Dev draws {', '.join(map(str, m['draws']))}; the fit on {len(m['declaration']['fit_pairs'])} pairs "
        f"({len(fit['grid'])} grid points), the check on {len(ch['pairs'])} ({ch['units']} units); per-execution "
        f"score classes {' / '.join(m['classes'])}; pair-clustered bootstrap 95 % intervals (`{rel}`).",
        "",
        f"Chosen: {point} (loss {fit['loss']:.3f}; the grid's losses {min(r['loss'] for r in fit['grid']):.3f}–"
        f"{max(r['loss'] for r in fit['grid']):.3f}). On the fit pairs the paper's shares are "
        f"{' / '.join(_pct(v) for v in fit['target'])}, the cell's at the chosen point "
        f"{' / '.join(_pct(v) for v in next(r for r in fit['grid'] if r['point'] == fit['chosen'])['shares'])}.",
        "",
        "| check pairs | top-10 P(score 4) per execution | success within 10 trials | score classes |",
        "|---|---|---|---|",
        f"| the cell at the chosen point | {_pct(ch['p_score4'])}{_ci(ch['p_score4_ci'], True)} | "
        f"{_pct(ch['success_within_10'])}{_ci(ch['success_within_10_ci'], True)} | "
        f"{' / '.join(_pct(v) for v in ch['shares'])} |",
        *_defaults_row(m),
        f"| the paper's robot (Table 3) | {_pct(ch['paper']['p_score4'])} | {_pct(ch['paper']['success_within_10'])} | "
        f"{' / '.join(_pct(v) for v in ch['paper']['shares'])} |",
        "",
        *_adoption_lines(m),
        f"Goals ({g['rule']}): P(score 4) {'met' if g['p_score4'] else 'not met'}, success within 10 "
        f"{'met' if g['success_within_10'] else 'not met'}.",
    ]
    return "\n".join(lines)


def _defaults_row(m: dict) -> list[str]:
    """The check pairs' row for the cell's defaults (runs since the second declaration)."""
    if "defaults" not in m:
        return []
    d, point = m["defaults"]["check"], ", ".join(f"{v}" for v in m["defaults"]["point"].values())
    return [
        f"| the cell's defaults ({point}) | {_pct(d['p_score4'])}{_ci(d['p_score4_ci'], True)} | "
        f"{_pct(d['success_within_10'])}{_ci(d['success_within_10_ci'], True)} | "
        f"{' / '.join(_pct(v) for v in d['shares'])} |"
    ]


def _adoption_lines(m: dict) -> list[str]:
    if "adoption" not in m:
        return []
    a = m["adoption"]
    verdict = "**adopted** as the cell's defaults" if a["adopted"] else "**not adopted**: the defaults stay"
    return [
        f"Adoption ({a['rule']}): total variation to the robot's check classes {a['tv_chosen']:.3f} (chosen) "
        f"against {a['tv_defaults']:.3f} (defaults): {verdict}.",
        "",
    ]


@table("sizing")
def sizing(root: Path) -> str:
    """The study rerun's report draws, sized on dev draws (``python -m bakgrasp.pipeline.emulate_sizing``)."""
    rel = "reports/paper/emulate_study/sizing.json"
    if not (root / rel).is_file():
        return f"Not run yet (`{rel}`)."
    m = read_json(root / rel)
    d, mod = m["declaration"], m["model"]
    n_units = len(m["units"])
    power = ", ".join(f"{n}: {_pct(p)}" for n, p in m["power_by_draws"])
    draws = (
        f"**{m['draws']} draws** per pair (report seeds {m['report_seeds'][0]}–{m['report_seeds'][-1]})"
        if m["draws"]
        else f"**no design up to {m['simulation']['max_draws']} draws** reaches it"
    )
    success = ", ".join(f"{k} {_pct(v)}" for k, v in m["success"].items())
    return "\n".join(
        [
            f"Dev draws {', '.join(map(str, m['dev_seeds']))} on {m['pairs']} pairs ({n_units} units, {m['runs']} "
            f"runs each; `{rel}`): success within {m['trials']} trials {success}.",
            "",
            f"Model: top-10's pair logits μ = {mod['mu']:.2f}, τ = {mod['tau']:.2f}, draw σ = {mod['sigma']:.2f}; "
            f"{d['method']}'s difference from {d['versus']}: mean {mod['diff']:+.3f}, spread by pair τ_e = "
            f"{mod['tau_effect']:.3f}, by draw σ_e = {mod['sigma_effect']:.3f}.",
            "",
            f"Simulated power to detect {d['delta']:.2f} ({d['alternative']}, α {d['alpha']}, pair-level sign-flip), "
            f"by draws per pair: {power}. For power {d['power']}: {draws}.",
        ]
    )


@table("topk-ranks")
def topk_ranks(root: Path) -> str:
    """Top-10's success by rank on the sizing's dev draws (``scripts/topk_ranks.py``): the goal's test."""
    return topk_ranks_table(root, f"{STUDY}/topk_ranks_dev.json", "the sizing's dev draws", goal=True)


@table("topk-ranks-report")
def topk_ranks_report(root: Path) -> str:
    """The same on the rerun's report units: descriptive (the goal is read on the dev draws)."""
    return topk_ranks_table(root, f"{STUDY}/topk_ranks.json", "the rerun's report draws", goal=False)


def topk_ranks_table(root: Path, rel: str, which: str, goal: bool) -> str:
    if not (root / rel).is_file():
        return f"Not run yet (`{rel}`)."
    m = read_json(root / rel)
    d, t = m["rank1_minus_rank10"], m["trend"]
    head = "| rank | " + " | ".join(str(r["rank"]) for r in m["per_rank"]) + " |"
    return "\n".join(
        [
            f"{m['units']} units ({m['pairs']} pairs × {which}, {m['runs_per_unit'][0]} runs each; "
            f"`{rel}`), per-execution P(score 4) at each of top-10's ranks, pair-clustered bootstrap 95 % intervals:",
            "",
            head,
            "|---" * (len(m["per_rank"]) + 1) + "|",
            "| P(4) | " + " | ".join(f"{_pct(r['p_score4'])}{_ci(r['ci95'], True)}" for r in m["per_rank"]) + " |",
            "",
            f"Rank 1 − rank 10: {100 * d['diff']:+.1f} points [{100 * d['ci95'][0]:+.1f}, {100 * d['ci95'][1]:+.1f}]; "
            f"logistic slope on the rank {t['slope']:+.2f} [{t['ci'][0]:+.2f}, {t['ci'][1]:+.2f}] (p {t['p']:.2f}). "
            + (
                f"Goal ({m['rule']}): **{'holds' if m['goal_holds'] else 'does not hold'}**."
                if goal
                else f"The goal's rule applied here: {'holds' if m['goal_holds'] else 'does not hold'} (descriptive)."
            ),
        ]
    )


@table("ladder-paper")
def ladder_paper(root: Path) -> str:
    return ladder_table(root, "reports/paper/emulate_fidelity/ladder.json")


# ------------------------------------------------------------------ the network against the baselines

VERDICT_ROWS = (
    ("overall maxF1", ("task", "overall", "maxF1")),
    ("overall MAP", ("task", "overall", "MAP")),
    ("ξ1 RMSE", ("stability", "xi1", "RMSE")),
    ("ξ2 RMSE", ("stability", "xi2", "RMSE")),
    ("ξ3 RMSE", ("stability", "xi3", "RMSE")),
    ("Spearman ξ̂2–ξ2", ("ranking", "spearman_xi2", None)),
    ("top-10 precision", ("ranking", "top10_precision", None)),
)


def _comparison(ev: dict, where: tuple[str, str, str | None]) -> dict | None:
    section, key, metric = where
    node = ev.get(section, {}).get(key)
    if node is None:
        return None
    return node.get("compare", {}).get(metric) if metric else node


def protocol_goals(p: str, ev: dict) -> list[tuple[str, bool]]:
    """The learned prior's goals (stated before the paper-profile runs that judge them), as (goal, met):

    * ``objects`` and ``variants``: on every ξ the network's RMSE is *ahead* of every baseline (the paired
      95 % interval of the difference below 0 for each, so its interval excludes the best baseline's
      value); overall maxF1 at or above the best baseline's; ξ2 RMSE ≤ 0.15;
    * ``categories``: maxF1 *ahead* of every baseline on at least 4 of the 6 tasks (a task its test set
      lacks cannot count).
    """
    if p == "categories":
        ahead = [t for t in PAPER_TASK if t != "overall" and ev["task"].get(t, {}).get("compare")]
        won = [t for t in ahead if ev["task"][t]["compare"]["maxF1"]["verdict"] == "ahead"]
        return [
            (f"maxF1 ahead of every baseline on ≥ 4 of 6 tasks ({len(won)}: {', '.join(won) or 'none'})", len(won) >= 4)
        ]
    rmse = [ev["stability"][x]["compare"]["RMSE"]["verdict"] == "ahead" for x in ("xi1", "xi2", "xi3")]
    f1 = ev["task"]["overall"]["compare"]["maxF1"]
    best = f1["best_baseline"]
    return [
        ("RMSE ahead of every baseline on every ξ", all(rmse)),
        (
            f"overall maxF1 ≥ the best baseline's ({_f(f1['values']['network']['value'])} vs "
            f"{_f(f1['values'][best]['value'])}, {best})",
            f1["values"]["network"]["value"] >= f1["values"][best]["value"],
        ),
        (f"ξ2 RMSE ≤ 0.15 ({_f(ev['stability']['xi2']['RMSE'])})", ev["stability"]["xi2"]["RMSE"] <= 0.15),
    ]


def verdict_table(ev: dict) -> list[str]:
    """One row a judged metric: the network and the best baseline with their intervals, the paired
    difference and the verdict against every baseline."""
    lines = [
        "| metric | network [95 % CI] | best baseline [95 % CI] | network − best [95 % CI] | verdict (all baselines) |",
        "|---|---|---|---|---|",
    ]
    tasks = [(f"{t} maxF1", ("task", t, "maxF1")) for t in PAPER_TASK if t != "overall" and t in ev["task"]]
    for label, where in (*VERDICT_ROWS[:2], *tasks, *VERDICT_ROWS[2:]):
        c = _comparison(ev, where)
        if not c:
            continue
        b = c["best_baseline"]
        net, base = c["values"]["network"], c["values"][b]
        lines.append(
            f"| {label} | {_f(net['value'])}{_ci(net['ci95'])} | {_f(base['value'])}{_ci(base['ci95'])} ({b}) | "
            f"{_ci(c['diff_ci95'][b]).strip() or '–'} | {c['verdict']} |"
        )
    return lines


@table("paper-verdicts")
def paper_verdicts(root: Path) -> str:
    """Per protocol of the paper profile: the network against the nearest, soft k-NN and local-geometry
    baselines on every judged metric, and the goals' verdicts (:func:`protocol_goals`)."""
    base = root / "reports/paper/learn"
    out = []
    for p in PROTOCOLS:
        f = base / p / "synthetic_eval.json"
        ev = read_json(f) if f.is_file() else None
        if not ev or "ranking" not in ev:
            out.append(f"- `{p}`: no report with the baselines' comparison committed yet (`{f.relative_to(root)}`).")
            continue
        ch = ev["baselines"]
        chosen = "; ".join(
            f"{n}: ξ k={c['xi']['k']}"
            + (f", m={c['xi']['m']}" if c["xi"]["m"] else "")
            + f", ζ k={c['zeta']['k']}"
            + (f", m={c['zeta']['m']}" if c["zeta"]["m"] else "")
            for n, c in ch.items()
            if n != "chosen_on"
        )
        top = ev["ranking"]["top10_precision"]
        out += [
            f"**`{p}`** ({ev['test']['objects']} test objects; k and m chosen on the validation split — {chosen}; "
            f"top-10 precision's chance: {_f(top['chance'])}):",
            "",
            *verdict_table(ev),
            "",
            *(f"- goal: {g} — **{'met' if ok else 'not met'}**" for g, ok in protocol_goals(p, ev)),
            "",
        ]
    return "\n".join(out).rstrip()


@table("learn-diagnosis")
def learn_diagnosis(root: Path) -> str:
    """Per protocol of the paper profile: the last epoch's training and validation error per ξ and BCE per
    task (a gap = over-fitting, both high = under-fitting), the best epoch, and ξ2's RMSE by simulated
    outcome and by standoff for the network and the best baseline (``scripts/diagnose.py`` draws them)."""
    base = root / "reports/paper/learn"
    out = []
    for p in PROTOCOLS:
        ev_f, tr_f = base / p / "synthetic_eval.json", base / p / "train.json"
        if not (ev_f.is_file() and tr_f.is_file()):
            continue
        ev, tr = read_json(ev_f), read_json(tr_f)
        if "diagnosis" not in ev or not tr.get("history"):
            out.append(f"- `{p}`: its committed reports predate the diagnosis (`{tr_f.relative_to(root)}`).")
            continue
        last = tr["history"][-1]
        keys = [f"xi{j}_mse" for j in (1, 2, 3)] + [f"bce_{t}" for t in catalog.TASKS if f"val_bce_{t}" in last]
        b = ev["stability"]["xi2"]["compare"]["RMSE"]["best_baseline"]
        out += [
            f"**`{p}`** ({tr['epochs']} epochs, best epoch {tr['best_epoch']}; "
            f"figure: `reports/paper/learn/{p}/diagnosis.png`):",
            "",
            "| last epoch | "
            + " | ".join(k.replace("_mse", " sq. error").replace("bce_", "BCE ") for k in keys)
            + " |",
            "|---|" + "---|" * len(keys),
            "| train | " + " | ".join(_f(last.get(f"train_{k}"), 4) for k in keys) + " |",
            "| validation | " + " | ".join(_f(last.get(f"val_{k}"), 4) for k in keys) + " |",
            "",
            f"| ξ2 RMSE by | grasps | network | {b} (best baseline) |",
            "|---|---|---|---|",
        ]
        for kind, groups in (("outcome", ev["diagnosis"]["by_outcome"]), ("standoff", ev["diagnosis"]["by_standoff"])):
            for name, g in groups.items():
                label = name if kind == "outcome" else f"d = {float(name) * 100:.1f} cm"
                out.append(f"| {kind}: {label} | {g['grasps']:,} | {_f(g['network'][1])} | {_f(g[b][1])} |")
        out.append("")
    return "\n".join(out).rstrip() or "No protocol's reports with the diagnosis committed yet."


def tried_rows(root: Path) -> list[tuple[str, str, dict, bool | None]]:
    """(name, change, train report, kept) of each network tried on the ``objects`` protocol
    (``reports/paper/learn/tried/<name>/``, made by ``scripts/paper_candidate.sh``), the reference (its
    ``change.json`` says ``"reference": true``: the network before the changes) first: a candidate is kept
    when its best validation loss is below the reference's (docs/model.md's rule; ``None`` for the reference)."""
    found = []
    for d in sorted((root / "reports/paper/learn/tried").glob("*/change.json")):
        found.append((read_json(d), read_json(d.parent / "train.json")))
    refs = [tr for ch, tr in found if ch.get("reference")]
    if not refs:
        return []
    best = refs[0]["best_val_loss"]
    found.sort(key=lambda r: not r[0].get("reference"))
    return [
        (ch["name"], ch["change"], tr, None if ch.get("reference") else tr["best_val_loss"] < best) for ch, tr in found
    ]


@table("learn-tried")
def learn_tried(root: Path) -> str:
    """The changes tried on the network, each on the ``objects`` protocol's validation split: best
    validation loss (the rule's criterion), the validation split's maxF1 and ξ RMSE, epochs and train time."""
    rows = tried_rows(root)
    if len(rows) < 2:
        return "No candidate's report committed yet (`scripts/paper_candidate.sh`)."
    out = [
        "| network | change | epochs (best) | best val. loss | val. maxF1 | val. RMSE ξ1 | ξ2 | ξ3 "
        "| train time | kept |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, change, tr, kept in rows:
        v = tr.get("validation", {})
        out.append(
            f"| {name} | {change} | {tr['epochs']} ({tr['best_epoch']}) | {_f(tr['best_val_loss'], 4)} | "
            f"{_f(v.get('maxF1'))} | {_f(v.get('RMSE_xi1'))} | {_f(v.get('RMSE_xi2'))} | {_f(v.get('RMSE_xi3'))} | "
            f"{tr['seconds'] / 60:.1f} min | {'–' if kept is None else ('**yes**' if kept else 'no')} |"
        )
    cmds = [read_json(d)["command"] for d in sorted((root / "reports/paper/learn/tried").glob("*/change.json"))]
    machine = rows[0][2].get("machine", {})
    out += [
        "",
        f"Validation split of `objects` ({rows[0][2]['val_objects']} objects); times on {machine.get('cpu', '?')} "
        f"({machine.get('precision', '?')}). Made by: " + "; ".join(f"`{c}`" for c in cmds) + ".",
    ]
    return "\n".join(out)


@table("planner-task-ranking")
def planner_task_ranking(root: Path) -> str:
    """The planner's orders on the ``variants`` protocol (``scripts/task_ranking.py``): per task the share of
    the top 10 on suitable parts, per rule, on the validation objects (what chose the default) and the test
    objects (the goal: ≥ 90 % on every task), with the chance level and the tasks' top-10 overlap."""
    f = root / "reports/paper/learn/variants/task_ranking.json"
    if not f.is_file():
        return "No task-ranking report committed yet (`scripts/task_ranking.py`)."
    d = read_json(f)
    ch = d["chosen_on_validation"]
    out = [
        "| task | split | objects | paper's order (ζ̂ > 0.5, then ξ̂2) | ζ̂ · ξ̂2 | chance |",
        "|---|---|---|---|---|---|",
    ]
    for split in ("val", "test"):
        for t, v in d[split]["suitable_top10"].items():
            cells = [f"{_f(v[r]['mean'])}{_ci(v[r]['ci95'])}" for r in ("xi2", "zeta_xi2")]
            out.append(f"| {t} | {split} | {v['xi2']['objects']} | {cells[0]} | {cells[1]} | {_f(v['chance'])} |")
    ov = {s: d[s]["overlap_top10"] for s in ("val", "test")}
    test = d["test"]["suitable_top10"]
    short = [t for t, v in test.items() if v[ch["default"]]["mean"] < 0.9]
    out += [
        "",
        f"Top-10 overlap between two tasks of one object (1: the order ignores the task): paper's "
        f"{_f(ov['test']['xi2']['mean'])}, ζ̂ · ξ̂2 {_f(ov['test']['zeta_xi2']['mean'])} (test). Mean share on "
        f"the validation objects: paper's {_f(ch['mean_suitable']['xi2'])}, ζ̂ · ξ̂2 "
        f"{_f(ch['mean_suitable']['zeta_xi2'])} — the rule makes **{ch['default']}** the planner's default. "
        f"Goal (≥ 90 % on every task, test): **{'met' if not short else 'not met'}**"
        + (f" (below on {', '.join(short)})." if short else "."),
    ]
    return "\n".join(out)


@table("bo-proxies")
def bo_proxies(root: Path) -> str:
    """How well each benchmark's φ informs f (``scripts/bo_proxies.py``): declared before any BO run on the
    low-fidelity Branins."""
    f = root / "reports/declared/bo_proxies.json"
    if not f.is_file():
        return "No proxy report committed yet (`scripts/bo_proxies.py`)."
    d = read_json(f)
    out = [
        "| benchmark | Spearman (φ-implied cost, f) | Pearson | φ's best 5 % in f's best 5 % (chance 0.05) "
        "| regret of φ's best point | median regret of a point |",
        "|---|---|---|---|---|---|",
    ]
    for name, v in d["benchmarks"].items():
        out.append(
            f"| {name} | {_f(v['spearman'])} | {_f(v['pearson'])} | {_f(v['top5_overlap'], 2)} | "
            f"{_f(v['regret_of_phi_best'])} | {_f(v['regret_median_point'])} |"
        )
    out += [
        "",
        f"{d['points']:,} Sobol points of each domain; made by `{d['provenance']['command']}` at commit "
        f"{d['provenance']['commit'][:7]}.",
    ]
    return "\n".join(out)


# ------------------------------------------------------------------ timings

PAPER_TOP10 = paper.TOP10


def best_baseline(node: dict, m: str) -> str:
    """The best baseline's value on metric ``m`` of a report node, with the network's verdict against all
    of them (the nearest transfer's value for a report from before the comparison)."""
    c = node.get("compare", {}).get(m)
    if not c:
        return _f(node["baseline"][m])
    b = c["best_baseline"]
    said = c["verdict"] if c["verdict"] == "no difference shown" else f"network {c['verdict']}"
    return f"{_f(c['values'][b]['value'])} ({b}; {said})"


def _learning_rows(root: Path) -> tuple[list[tuple[str, ...]], list[str]]:
    """The paper-profile network's headline rows and the metrics on which the baseline is ahead."""
    f = root / "reports/paper/learn/synthetic_eval.json"
    if not f.is_file():
        return [], []
    ev, src = read_json(f), "`reports/paper/learn/synthetic_eval.json`"
    o, x2, behind = ev["task"]["overall"], ev["stability"]["xi2"], []

    rows = []
    for j, m in enumerate(("maxF1", "MAP")):
        rows.append(
            (
                f"TOG-CNN, paper profile, held-out objects: overall {m}",
                f"{o[m]:.3f}{_ci(o['ci95'][m])}",
                f"{o['chance'][m]:.3f}",
                best_baseline(o, m),
                f"{PAPER_TASK['overall'][j]:.3f}",
                src,
            )
        )
    rows.append(
        (
            "the same network: ξ2 RMSE (lower is better)",
            f"{x2['RMSE']:.3f}{_ci(x2['ci95']['RMSE'])}",
            "–",
            best_baseline(x2, "RMSE"),
            f"{PAPER_XI['xi2'][0]:.3f}",
            src,
        )
    )
    for label, where in VERDICT_ROWS:
        c = _comparison(ev, where)
        if c and c["verdict"] == "behind":
            behind.append(label)
        elif not c and where[0] != "ranking":  # a report from before the comparison: the nearest transfer's values
            node = ev[where[0]][where[1]]
            worse = node["baseline"][where[2]] is not None and (
                node["baseline"][where[2]] < node[where[2]]
                if where[2] == "RMSE"
                else node["baseline"][where[2]] > node[where[2]]
            )
            if worse:
                behind.append(label)
    return rows, behind


def _calibration_row(root: Path) -> list[tuple[str, ...]]:
    """The emulated cell against the paper's robot on Table 3's check pairs (the adopted point's figures)."""
    f = root / "reports/paper/emulate_fidelity/calibration.json"
    if not f.is_file() or "defaults" not in read_json(f):
        return []
    m = read_json(f)
    ch = m["check"] if m["adoption"]["adopted"] else m["defaults"]["check"]
    which = "the calibrated point" if m["adoption"]["adopted"] else "its defaults, kept by the adoption rule"
    return [
        (
            f"Emulated cell ({which}) on Table 3's {len(ch['pairs'])} check pairs: top-10's P(score 4) per "
            "execution / units with a Success within 10",
            f"{_pct(ch['p_score4'])}{_ci(ch['p_score4_ci'], True)} / "
            f"{_pct(ch['success_within_10'])}{_ci(ch['success_within_10_ci'], True)}",
            "–",
            "–",
            f"{_pct(ch['paper']['p_score4'])} / {_pct(ch['paper']['success_within_10'])} on the same pairs",
            "`reports/paper/emulate_fidelity/calibration.json`",
        )
    ]


def _emulation_rows(root: Path) -> list[tuple[str, ...]]:
    f = root / STUDY / "summary.json"
    if not f.is_file():
        return _calibration_row(root)
    s, src = read_json(f), f"`{STUDY}/summary.json`"
    top, rnd = s["methods"]["topk"], s["methods"].get("random", {})
    bo = {m: v for m, v in s["methods"].items() if m not in ("topk", "random") and v.get("vs_topk")}
    best = max(bo, key=lambda m: bo[m]["vs_topk"]["diff"]) if bo else None
    rows = [
        (
            f"Emulated robot, {s['units']} units: top-10 has a Success within {s['trials']} trials",
            f"{_pct(top['success'])}{_ci(top['success_ci95'], pct=True)}",
            f"random search {_pct(rnd['success'])}" if rnd else "–",
            "–",
            PAPER_TOP10,
            src,
        )
    ]
    pr = s.get("primary")
    if pr:  # the pre-registered primary hypothesis (#31): its own test, not adjusted
        rows.append(
            (
                f"pre-registered primary test: {pr['hypothesis']}, {pr['pairs']} pairs, points",
                f"{100 * pr['diff']:+.1f} [{100 * pr['ci95'][0]:+.0f}, {100 * pr['ci95'][1]:+.0f}], "
                f"p = {pr['p']:.3g}: {pr['verdict']}",
                f"random − top-10: {_diff(rnd.get('vs_topk'))}" if rnd else "–",
                "–",
                "BO-BAK above top-10",
                src,
            )
        )
    if best and not pr:
        rows.append(
            (
                f"the best BO method ({STUDY_METHODS.get(best, best)}) minus top-10, points",
                _diff(bo[best]["vs_topk"]),
                f"random − top-10: {_diff(rnd.get('vs_topk'))}",
                "–",
                "BO-BAK above top-10",
                src,
            )
        )
    return [*_calibration_row(root), *rows]


@table("summary")
def summary(root: Path) -> str:
    """The README's one screen: each result's headline with its interval, chance level, baseline and the
    paper's figure; the full tables are in docs/results.md."""
    learn, behind = _learning_rows(root)
    rows = list(learn)
    q = root / "reports/synthetic_eval.json"
    if q.is_file():
        ev = read_json(q)
        o = ev["task"]["overall"]
        rows.append(
            (
                f"quick profile (`make repro`, {ev['test']['objects']} test objects): overall MAP",
                f"{o['MAP']:.3f}{_ci(o['ci95']['MAP'])}",
                f"{o['chance']['MAP']:.3f}",
                best_baseline(o, "MAP"),
                f"{PAPER_TASK['overall'][1]:.3f}",
                "`reports/synthetic_eval.json`",
            )
        )
    claims, fast = bo_claims(root, PAPER_BO), bo_claims(root, PAPER_BO_FAST)
    if fast and not claims:
        rows.append(
            (
                "BO, paper profile (40 runs × 100 trials, the shortcut engine; the converged rerun is pending): the "
                "paper's claims that hold here",
                f"{sum(fast.values())} of {len(fast)}",
                "–",
                "–",
                f"{len(fast)} of {len(fast)}",
                f"`{PAPER_BO_FAST}/`",
            )
        )
    if claims:
        differ = sum(fast.get(k, v) != v for k, v in claims.items())
        rows.append(
            (
                "BO, paper profile (40 runs × 100 trials, converged engine): the paper's claims that hold here",
                f"{sum(claims.values())} of {len(claims)} ({differ} differ from the shortcut engine's verdicts, "
                f"{sum(fast.values())} of {len(fast)})",
                "–",
                "–",
                f"{len(claims)} of {len(claims)}",
                f"`{PAPER_BO}/`",
            )
        )
    v = branin_verdict(root)
    if v is not None:
        rows.append(
            (
                "BO beyond the paper (Branin, φ a biased low-fidelity simulator): BAK keeps k_φ's gain / avoids "
                "its loss",
                f"{'yes' if v['keeps the gain'] else 'no'} / {'yes' if v['avoids the loss'] else 'no'}",
                "–",
                "SE, k_φ",
                "–",
                f"`{PAPER_BO}/` (docs/results.md)",
            )
        )
    rows += _emulation_rows(root)
    lines = ["| result | here [95 % CI] | chance | baseline | paper | report |", "|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    if learn:
        lines += [
            "",
            "Baseline: the best of the nearest, soft k-NN and local-geometry label transfers (docs/metrics.md), "
            "with the network's verdict against all of them. "
            + (
                f"A baseline is ahead of the network on {', '.join(behind)}."
                if behind
                else "No baseline is ahead of the network on a judged metric."
            ),
        ]
    if claims:
        changed = [k for k, v in claims.items() if k in fast and fast[k] != v]
        lines += [
            "",
            "BO: the verdicts are the converged engine's (every member's GP fit and acquisition to L-BFGS-B's "
            "convergence). "
            + (
                "Where they differ from the shortcut engine's (a few Adam steps per trial, the verdicts until this "
                "round): "
                + "; ".join(
                    f"*{k}* {'holds' if claims[k] else 'does not hold'} (shortcut: "
                    f"{'holds' if fast[k] else 'does not hold'})"
                    for k in changed
                )  # fmt: skip
                + " (docs/results.md)."
                if changed
                else "Each is the same as the shortcut engine's (a few Adam steps per trial, the verdicts until this "
                "round)."
            ),
        ]
    return "\n".join(lines)


@table("measured")
def measured(root: Path) -> str:
    """Timings of the committed paper-profile runs and of the speed benchmarks (``reports/benchmarks/``)."""
    r = root / "reports"
    rows = []  # the quick profile's own timings are left out: `make repro` rewrites them on every machine
    paper = r / "paper"
    if (paper / "learn/train.json").is_file():
        pt, ps = read_json(paper / "learn/train.json"), read_json(paper / "learn/simulate.json")
        rows.append(
            (
                "simulate, paper profile",
                f"{ps['objects']} objects in {ps['seconds'] / 60:.1f} min",
                "paper profile",
                "reports/paper/learn/simulate.json",
            )
        )
        rows.append(
            (
                "train, paper profile",
                f"{pt['epochs']} epochs in {pt['seconds'] / 60:.1f} min, "
                f"{pt['train_samples_per_s']:,.0f} grasp samples/s",
                "paper profile",
                "reports/paper/learn/train.json",
            )
        )
    for folder in (PAPER_BO, PAPER_BO_FAST):
        if (root / folder / "summary.json").is_file():
            b = read_json(root / folder / "summary.json")
            rows.append(
                (
                    f"bo_bench, paper profile, engine `{b.get('engine', 'fast')}`",
                    f"{b['seconds'] / 60:.1f} min ({', '.join(k for k in b if k in BENCH_NAMES)}"
                    + (", the φ study" if "phi_study" in b else "")
                    + ")",
                    "paper profile",
                    f"{folder}/summary.json",
                )
            )
    if (root / STUDY / "emulate.json").is_file():
        e = read_json(root / STUDY / "emulate.json")
        rows.append(
            (
                "emulate, paper profile, the study's report draws",
                f"perception + scoring "
                f"{e['perception_seconds']['mean']:.2f} s per object (max {e['perception_seconds']['max']:.2f} s)",
                "paper profile",
                f"{STUDY}/emulate.json",
            )
        )
    for f in sorted((r / "benchmarks").glob("*.json")):
        b = read_json(f)
        rows.append(
            (
                f"benchmark `{f.stem}`",
                b["summary"],
                f"`.venv/bin/python benchmarks/{f.stem}.py`",
                f"reports/benchmarks/{f.name}",
            )
        )
    lines = ["| what | figure | made by | report |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | `{d}` |" for a, b, c, d in rows]
    return "\n".join(lines)


# ------------------------------------------------------------------ the command


def render(readme: str, root: Path) -> str:
    def fill(m: re.Match) -> str:
        name = m["name"]
        if name not in TABLES:
            raise KeyError(f"README.md: unknown generated block {name!r} (known: {', '.join(TABLES)})")
        try:
            body = TABLES[name](root).rstrip("\n") + "\n"
        except FileNotFoundError as exc:
            body = f"*(not generated: {exc})*\n"
        return m.group(1) + body + m.group(4)

    return BLOCK.sub(fill, readme)


PAGES = ("README.md", "docs/results.md", "docs/model.md", "docs/bo.md", "docs/emulate.md")  # with generated blocks


@contextlib.contextmanager
def committed_tree(root: Path, rev: str = "HEAD", paths: tuple[str, ...] = (*PAGES, "reports")):
    """A temporary folder holding ``paths`` as committed at ``rev`` (``git archive``): what the README check
    compares, so that a user's own ``make repro`` (which rewrites ``reports/``) never fails ``make test``.
    Outside a git checkout: ``root`` itself."""
    try:
        blob = subprocess.run(
            ["git", "-C", str(root), "archive", "--format=tar", rev, "--", *paths], capture_output=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        yield root
        return
    with tempfile.TemporaryDirectory(prefix="bakgrasp-committed-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
            tar.extractall(tmp, filter="data")
        yield Path(tmp)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bakgrasp.pipeline.readme", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 (showing the difference) if a page is stale")
    ap.add_argument("--root", type=Path, default=Path.cwd())
    a = ap.parse_args(argv)
    stale = 0
    for name in PAGES:
        path = a.root / name
        old = path.read_text(encoding="utf-8")
        new = render(old, a.root)
        blocks = len(BLOCK.findall(new))
        if a.check:
            if new != old:
                sys.stdout.writelines(
                    difflib.unified_diff(
                        old.splitlines(True), new.splitlines(True), name, f"{name} (from the reports)", n=1
                    )
                )
                print(f"{name} differs from the committed reports: run `make readme`", file=sys.stderr)
                stale += 1
            else:
                print(f"{name} matches the reports ({blocks} generated blocks)")
            continue
        if new != old:
            with atomic_open(path, "w", encoding="utf-8") as f:
                f.write(new)
        print(f"{name}: {blocks} generated blocks written")
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
