"""README figures generated from the committed reports: ``python -m bakgrasp.readme [--check]``.

README.md holds blocks between ``<!-- BEGIN generated: NAME -->`` and ``<!-- END generated: NAME -->``;
each NAME is a function here that reads report files under ``reports/`` and returns the block's
markdown.  ``make readme`` rewrites every block; ``make readme-check`` (and the test suite) exits
non-zero, showing the difference, when README and the reports disagree — a figure cannot drift from the
file it comes from.  A block whose report is missing says so in the README instead of a stale number.
"""
from __future__ import annotations

import argparse
import csv
import difflib
import re
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from .io import read_json

BLOCK = re.compile(r"(<!-- BEGIN generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- END generated: (?P=name) -->)",
                   re.S)
PAPER_TASK = {"handover": (0.892, 0.930), "screw": (0.988, 0.990), "cut": (0.764, 0.877), "pour": (0.874, 0.963),
              "support": (0.952, 0.964), "pound": (0.940, 0.948), "overall": (0.909, 0.943)}
PAPER_XI = {"xi1": (0.184, 0.651), "xi2": (0.173, 0.902), "xi3": (0.206, 0.688)}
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


def _ci(v) -> str:
    return "" if not v else f" [{v[0]:.3f}, {v[1]:.3f}]"


def learning_tables(ev: dict) -> str:
    """The task and stability tables of one evaluation report: ours with 95 % intervals (when the report has
    them), the chance level (all-positive predictor), the geometric baseline, the paper's."""
    has_base = any("baseline" in v for v in ev["task"].values())
    lines = ["| Task | maxF1 | MAP | chance maxF1 / MAP | " + ("baseline maxF1 / MAP | " if has_base else "")
             + "paper maxF1 | paper MAP |", "|---|---|---|---|" + ("---|" if has_base else "") + "---|---|"]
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
    lines += ["", "| Stability | RMSE | " + ("baseline RMSE | " if has_base else "") + f"{k} (random ranking) | "
              "paper RMSE | paper P@100 |", "|---|---|" + ("---|" if has_base else "") + "---|---|---|"]
    for x, v in ev["stability"].items():
        p = tuple(f"{v:.3f}" for v in PAPER_XI[x])
        ci = v.get("ci95", {})
        base = f"{_f(v['baseline']['RMSE'])} | " if has_base and "baseline" in v else ("– | " if has_base else "")
        lines.append(f"| ξ{x[-1]} | {_f(v['RMSE'])}{_ci(ci.get('RMSE'))} | {base}{_f(v[k])}{_ci(ci.get(k))} "
                     f"({_f(v[k + '_random'])}) | {p[0]} | {p[1]} |")
    if "novelty" in ev:
        nv = ev["novelty"]
        lines += ["", f"Protocol `{ev.get('protocol', 'objects')}`; test objects' nearest-training voxel IoU: median "
                  f"{nv['iou_median']:.3f} (10–90 %: {nv['iou_q10']:.3f}–{nv['iou_q90']:.3f}). Intervals: 95 % bootstrap "
                  "over test objects (none where a task has one test object); chance: the all-positive predictor; "
                  "baseline: nearest-neighbour transfer from the most similar training object (docs/metrics.md)."]
    return "\n".join(lines)


@table("quick-learning")
def quick_learning(root: Path) -> str:
    ev, tr = read_json(root / "reports/synthetic_eval.json"), read_json(root / "reports/train.json")
    sh = read_json(root / "reports/shard.json")
    o = ev["task"]["overall"]
    worst = max(v["RMSE"] for v in ev["stability"].values())
    above = all(v["MAP"] is not None and v["MAP"] > all_positive(v)[1] for t, v in ev["task"].items()
                if t not in ("overall", "mean") and all_positive(v))
    checks = {"overall maxF1 ≥ 0.8": o["maxF1"] >= QUICK_GOALS["maxF1"], "overall MAP ≥ 0.85": o["MAP"] >= QUICK_GOALS["MAP"],
              "every ξ RMSE ≤ 0.25": worst <= QUICK_GOALS["RMSE"], "every task's MAP above its all-positive MAP": above}
    missed = [k for k, ok in checks.items() if not ok]
    head = (f"Quick profile (`make repro`: {sh['objects']} objects, {sh['splits']['train']} train / {sh['splits']['val']} "
            f"val / {sh['splits']['test']} test; {tr['epochs']} epochs, best epoch {tr['best_epoch']}), test split "
            f"(`reports/synthetic_eval.json`):")
    verdict = ("The quick goals (overall maxF1 ≥ 0.8, overall MAP ≥ 0.85, every ξ RMSE ≤ 0.25, every task's MAP "
               "above its all-positive level) hold." if not missed else
               f"**The quick goals do not all hold**: {', '.join(missed)} is missed (overall maxF1 {_f(o['maxF1'])}, "
               f"MAP {_f(o['MAP'])}, largest ξ RMSE {_f(worst)}).")
    return "\n".join([head, "", learning_tables(ev), "", verdict + " " + baseline_verdict(ev)])


def baseline_verdict(ev: dict) -> str:
    """Where the network stands against the geometric baseline (MAP), per task and overall."""
    rows = [(t, v) for t, v in ev["task"].items() if t not in ("mean",) and v.get("baseline") and v["MAP"] is not None]
    if not rows:
        return ""
    below = [t for t, v in rows if t != "overall" and v["baseline"]["MAP"] is not None and v["MAP"] < v["baseline"]["MAP"]]
    o = ev["task"].get("overall", {})
    side = "below" if o.get("baseline") and o["MAP"] < o["baseline"]["MAP"] else "above"
    return (f"Against the geometric baseline the network's MAP is lower on {len(below)} of {len(rows) - 1} tasks "
            f"({', '.join(below) or 'none'}) and {side} it overall: on this test set, copying the labels of the nearest "
            "training object's grasps is " + ("as good or better." if side == "below" else "worse."))


@table("paper-learning")
def paper_learning(root: Path) -> str:
    base = root / "reports/paper/learn"
    ev, tr, sh = (read_json(base / f) for f in ("synthetic_eval.json", "train.json", "shard.json"))
    head = (f"Paper profile ({sh['objects']} objects, {sh['grasps']:,} grasps; {sh['splits']['train']} train / "
            f"{sh['splits']['val']} val / {sh['splits']['test']} test objects; {tr['epochs']} epochs, best epoch "
            f"{tr['best_epoch']}; training took {tr['seconds'] / 60:.1f} min on the machine that made it), test split "
            f"(`reports/paper/learn/synthetic_eval.{{json,md}}`, figures in `reports/paper/learn/eval/`):")
    return "\n".join([head, "", learning_tables(ev)])


PROTOCOLS = ("objects", "variants", "categories")


@table("paper-protocols")
def paper_protocols(root: Path) -> str:
    """Issue #17's three protocols on the paper profile: overall and per-task MAP with 95 % intervals beside
    the chance level and the geometric baseline, the test set's novelty, and the goals' verdicts."""
    base = root / "reports/paper/learn"
    found = {p: read_json(base / p / "synthetic_eval.json") for p in PROTOCOLS if (base / p / "synthetic_eval.json").is_file()}
    if not found:
        return "No protocol run committed yet (`reports/paper/learn/<protocol>/`)."
    tasks = [t for t in PAPER_TASK if t != "overall"]
    lines = ["| protocol | test objects | novelty (IoU median) | overall MAP [95 % CI] | chance | baseline | "
             + " | ".join(f"{t} MAP (baseline)" for t in tasks) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(tasks)]
    verdicts = []
    for p, ev in found.items():
        o = ev["task"]["overall"]
        cells = []
        for t in tasks:
            v = ev["task"].get(t)
            cells.append("–" if not v or v["MAP"] is None else
                         f"{v['MAP']:.3f}{_ci(v.get('ci95', {}).get('MAP'))} ({_f(v['baseline']['MAP'])})")
        lines.append(f"| `{p}` | {ev['test']['objects']} | {ev['novelty']['iou_median']:.3f} | "
                     f"{o['MAP']:.3f}{_ci(o['ci95']['MAP'])} | {o['chance']['MAP']:.3f} | {_f(o['baseline']['MAP'])} | "
                     + " | ".join(cells) + " |")
        above = [t for t in tasks if t in ev["task"] and ev["task"][t].get("ci95", {}).get("MAP")
                 and ev["task"][t]["ci95"]["MAP"][0] > max(ev["task"][t]["chance"]["MAP"], ev["task"][t]["baseline"]["MAP"] or 0)]
        present = [t for t in tasks if t in ev["task"] and ev["task"][t]["MAP"] is not None]
        beats = [t for t in present if ev["task"][t]["MAP"] > (ev["task"][t]["baseline"]["MAP"] or 0)]
        if p == "variants":
            ok = o["MAP"] >= 0.9 and len(above) == len(present)
            verdicts.append(f"`variants` goal (overall MAP ≥ 0.9, every task's interval above chance and baseline): "
                            f"{'met' if ok else 'not met'} — overall MAP {o['MAP']:.3f}; intervals above both on "
                            f"{len(above)} of {len(present)} tasks.")
        elif p == "categories":
            verdicts.append(f"`categories` goal (MAP above the baseline on ≥ 4 of 6 tasks): "
                            f"{'met' if len(beats) >= 4 else 'not met'} — above on {len(beats)} of {len(present)} "
                            f"tasks present in its test set ({', '.join(beats) or 'none'}).")
        else:
            verdicts.append(f"`objects`: MAP above the baseline on {len(beats)} of {len(present)} tasks.")
    pp = base / "perceived" / "synthetic_eval.json"
    if pp.is_file():
        ev = read_json(pp)
        o = ev["task"]["overall"]
        full = found.get("objects", {}).get("task", {}).get("overall")
        drop = None if full is None else full["MAP"] - o["MAP"]
        pc = ev["perceived"]
        verdicts.append(f"`perceived` (the `objects` test set, one noisy depth view each, {pc['objects']} objects, "
                        f"{pc['candidates_per_object']:.0f} candidates each, reconstruction error "
                        f"{pc['surface_error_mm']:.1f} mm): overall MAP {o['MAP']:.3f}{_ci(o['ci95']['MAP'])} against "
                        f"chance {o['chance']['MAP']:.3f}"
                        + ("" if drop is None else f"; the drop from the full meshes is {drop:.3f} — the goal "
                           f"(≤ 0.05) is {'met' if drop <= 0.05 else 'not met'}") + ".")
    return "\n".join(lines + [""] + [f"- {v}" for v in verdicts])


# ------------------------------------------------------------------ BO

BENCH_NAMES = {"ackley2d": "Ackley 2-D [−10,10]", "ackley2d_far": "Ackley 2-D [−100,100]",
               "ackley10d": "Ackley 10-D [−10,10]", "rastrigin10d": "Rastrigin 10-D [−5,5]"}
METHOD_NAMES = {"random": "random", "se": "SE", "phi": "k_φ", "sum": "k_sum", "bak": "BAK", "pibo": "πBO",
                "bak_pibo": "BAK+πBO"}


def _curve_means(path: Path) -> dict[str, dict[int, float]]:
    out: dict[str, dict[int, float]] = {}
    with path.open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            out.setdefault(row["method"], {})[int(row["trial"])] = float(row["mean"])
    return out


@table("paper-bo")
def paper_bo(root: Path) -> str:
    base = root / "reports/paper/bo"
    s = read_json(base / "summary.json")
    methods = [m for m in METHOD_NAMES if m in s["ackley2d"]]
    runs, trials = s["ackley2d"]["se"]["runs"], s["ackley2d"]["se"]["trials"]
    marks = [t for t in (20, 40, trials) if t <= trials]
    lines = [f"Mean best cost so far over {runs} runs at trial {' / '.join(map(str, marks))} (the optimum is 0); ± is "
             f"the 95 % Student-t half-width at trial {trials}; the lowest of each column in bold "
             "(`reports/paper/bo/summary.json` and the curves' CSV files).", "",
             "| benchmark | " + " | ".join(METHOD_NAMES[m] for m in methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for b, label in BENCH_NAMES.items():
        if b not in s:
            continue
        means = _curve_means(base / f"{b}.csv")
        nd = 1 if b.startswith("rastrigin") else 2
        best = {t: min(means[m][t] for m in methods) for t in marks}
        cells = []
        for m in methods:
            vals = [f"**{means[m][t]:.{nd}f}**" if means[m][t] == best[t] else f"{means[m][t]:.{nd}f}" for t in marks]
            cells.append(" / ".join(vals) + f" ± {s[b][m]['ci95']:.{nd}f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@table("phi-study")
def phi_study(root: Path) -> str:
    s = read_json(root / "reports/paper/bo/summary.json")["phi_study"]
    first = next(iter(s.values()))["exact"]
    methods = [m for m in ("se", "phi", "sum", "bak", "pibo", "bak_pibo") if m in first]
    m0 = first[methods[0]]
    lines = [f"Final mean best cost (trial {m0['trials']}, {m0['runs']} runs, ± the 95 % Student-t half-width) with "
             "degraded warpings (definitions in [docs/bo.md](docs/bo.md)); SE does not use φ, so its column is the "
             "same in every row (`reports/paper/bo/summary.json`, `phi_study`).", "",
             "| benchmark, φ | " + " | ".join(METHOD_NAMES[m] for m in methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for b, variants in s.items():
        for v, rows in variants.items():
            label = BENCH_NAMES[b].split(" [")[0]
            lines.append(f"| {label}, {v} | " + " | ".join(f"{rows[m]['final_mean']:.2f} ± {rows[m]['ci95']:.2f}"
                                                          for m in methods) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------ emulation

EMULATE_RUNS = (("paper profile, seed 0 (the default)", "reports/paper/emulate"),
                ("paper profile, seed 1", "reports/paper/emulate_seed1"),
                ("paper profile, seed 2", "reports/paper/emulate_seed2"))
EMU_METHODS = ("topk", "se", "phi", "bak", "random")


def pair_successes(topk_md: Path) -> dict[str, dict[str, float]]:
    """Per pair, top-10's Success (1/0) and each BO method's fraction of runs with one, from the per-pair
    table of an emulate report's ``topk.md``."""
    lines = topk_md.read_text(encoding="utf-8").splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| object | task | top-10 |"))
    heads = [h.strip() for h in lines[start].strip("|").split("|")]
    out: dict[str, dict[str, float]] = {}
    for ln in lines[start + 2:]:
        if not ln.startswith("|"):
            break
        cells = [c.strip() for c in ln.strip("|").split("|")]
        row = {"topk": 0.0 if cells[2] == "–" else 1.0}
        for h, c in zip(heads[3:], cells[3:]):
            k, n = c.split("/")
            row[h] = int(k) / int(n)
        out[f"{cells[0]}/{cells[1]}"] = row
    return out


def pooled(pairs: list[dict[str, float]], seed: int = 0, draws: int = 4000) -> dict[str, tuple[float, list[float]]]:
    """Mean success per method over pairs and its 95 % pair-bootstrap interval (and minus top-10's)."""
    idx = np.random.default_rng(seed).integers(0, len(pairs), size=(draws, len(pairs)))
    per = {m: np.asarray([p[m] for p in pairs]) for m in EMU_METHODS}
    boot = {m: v[idx].mean(axis=1) for m, v in per.items()}
    out: dict[str, tuple[float, list[float]]] = {}
    for m, v in per.items():
        out[m] = (float(v.mean()), list(np.quantile(boot[m], [0.025, 0.975])))
        if m != "topk":
            out[m + "-topk"] = (float((v - per["topk"]).mean()), list(np.quantile(boot[m] - boot["topk"], [0.025, 0.975])))
    return out


@table("paper-emulate")
def paper_emulate(root: Path) -> str:
    head = "| Success within 10 trials (top-10: pairs; BO: pairs × runs) | " + " | ".join(
        ("top-10" if m == "topk" else f"BO `{m}`" if m != "random" else "`random`") for m in EMU_METHODS) + " |"
    lines = [head, "|---" * (len(EMU_METHODS) + 1) + "|"]
    all_pairs = []
    for label, folder in EMULATE_RUNS:
        rep = read_json(root / folder / "emulate.json")
        rate = rep["success_rate"]
        lines.append(f"| {label} | " + " | ".join(_pct(rate[m]) for m in EMU_METHODS) + " |")
        all_pairs += list(pair_successes(root / folder / "topk.md").values())
    p = pooled(all_pairs)
    runs = read_json(root / EMULATE_RUNS[0][1] / "emulate.json")["runs"]
    lines.append(f"| **{len(EMULATE_RUNS)} seeds pooled** ({len(all_pairs)} pairs, {len(all_pairs) * runs} runs per "
                 "method), 95 % pair-bootstrap CI | " + " | ".join(
                     f"**{_pct(p[m][0])}** [{100 * p[m][1][0]:.0f}, {100 * p[m][1][1]:.0f}]" for m in EMU_METHODS) + " |")
    lines.append(f"| {len(EMULATE_RUNS)} seeds, method − top-10 on the same pairs, 95 % CI | – | " + " | ".join(
        f"[{100 * p[m + '-topk'][1][0]:+.0f}, {100 * p[m + '-topk'][1][1]:+.0f}]" for m in EMU_METHODS[1:]) + " |")
    quick = read_json(root / "reports/emulate.json")
    lines.append(f"| quick profile (`make repro`, quick network, {quick['pairs']} pairs × {quick['runs']} runs) | "
                 + " | ".join(_pct(quick["success_rate"][m]) for m in EMU_METHODS) + " |")
    return "\n".join(lines)


@table("standoff")
def standoff(root: Path) -> str:
    rep = read_json(root / "reports/paper/emulate/emulate.json")
    lines = ["| standoff d | executed | No lift | Lift failed | Wrong grasp | Success |", "|---|---|---|---|---|---|"]
    for b in rep["by_standoff"]:
        lo, hi = b["d_cm"]
        lines.append(f"| {lo:.0f}–{hi:.0f} cm | {b['executed']} | {_pct(b['no_lift'])} | {_pct(b['lift_failed'])} | "
                     f"{_pct(b['wrong_grasp'])} | {_pct(b['success'])} |")
    return "\n".join(lines)


# ------------------------------------------------------------------ timings

@table("measured")
def measured(root: Path) -> str:
    """Timings of the committed paper-profile runs and of the speed benchmarks (``reports/benchmarks/``)."""
    r = root / "reports"
    rows = []  # the quick profile's own timings are left out: `make repro` rewrites them on every machine
    paper = r / "paper"
    if (paper / "learn/train.json").is_file():
        pt, ps = read_json(paper / "learn/train.json"), read_json(paper / "learn/simulate.json")
        rows.append(("simulate, paper profile", f"{ps['objects']} objects in {ps['seconds'] / 60:.1f} min", "paper profile",
                     "reports/paper/learn/simulate.json"))
        rows.append(("train, paper profile", f"{pt['epochs']} epochs in {pt['seconds'] / 60:.1f} min, "
                     f"{pt['train_samples_per_s']:,.0f} grasp samples/s", "paper profile", "reports/paper/learn/train.json"))
    if (paper / "bo/summary.json").is_file():
        rows.append(("bo_bench, paper profile", f"{read_json(paper / 'bo/summary.json')['seconds'] / 60:.1f} min",
                     "paper profile", "reports/paper/bo/summary.json"))
    for label, folder in EMULATE_RUNS[:1]:
        e = read_json(root / folder / "emulate.json")
        rows.append((f"emulate, {label}", f"perception + scoring {e['perception_seconds']['mean']:.2f} s per object "
                     f"(max {e['perception_seconds']['max']:.2f} s)", "paper profile", f"{folder}/emulate.json"))
    for f in sorted((r / "benchmarks").glob("*.json")):
        b = read_json(f)
        rows.append((f"benchmark `{f.stem}`", b["summary"], f"`.venv/bin/python benchmarks/{f.stem}.py`",
                     f"reports/benchmarks/{f.name}"))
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bakgrasp.readme", description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 (showing the difference) if README.md is stale")
    ap.add_argument("--root", type=Path, default=Path.cwd())
    a = ap.parse_args(argv)
    path = a.root / "README.md"
    old = path.read_text(encoding="utf-8")
    new = render(old, a.root)
    if a.check:
        if new != old:
            sys.stdout.writelines(difflib.unified_diff(old.splitlines(True), new.splitlines(True), "README.md",
                                                       "README.md (from the reports)", n=1))
            print("README.md differs from the committed reports: run `make readme`", file=sys.stderr)
            return 1
        print(f"README.md matches the reports ({len(BLOCK.findall(old))} generated blocks)")
        return 0
    if new != old:
        from .io import atomic_open

        with atomic_open(path, "w", encoding="utf-8") as f:
            f.write(new)
    print(f"README.md: {len(BLOCK.findall(new))} generated blocks written")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
