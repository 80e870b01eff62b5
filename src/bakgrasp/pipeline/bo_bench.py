"""The ``bo_bench`` stage: the paper's synthetic BO benchmarks (Sec. 4.1) and a φ-quality study (the curves'
statistics, figures and CSV: :mod:`.curves`).

For each benchmark in ``bench.names`` every method of ``bo.methods`` (random, se, phi, sum, bak) runs
``bo.runs`` times for ``bo.trials`` trials, all runs × methods batched in one engine.  The φ study
repeats the informed methods with degraded φ (``noisy``, ``biased``, ``misleading``); ``se`` and
``random`` do not see φ, so their curves are shared with the main run.

Outputs: ``reports/bo/summary.json``, per benchmark ``reports/bo/<bench>.png`` (mean best-so-far cost
per trial with 95 % Student-t bands, as the paper's figure) and ``<bench>.csv`` (long format for
``dvc plots``), ``reports/bo/phi_study.{png,csv}``, and the raw best-so-far curves ``data/bo/<bench>.npz`` (with
``bak_kernel`` [runs, trials]: the kernel each BAK trial used, 0 = k_SE, 1 = k_φ, −1 = initial point).  MLflow: the
stage run with a child per (bench, method, φ variant) whose
``best_so_far_mean`` is a step metric (step = trial).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.quasirandom import SobolEngine

from ..bo.curves import (
    bench_title,
    curve_rows,
    curve_stats,
    engine_label,
    mean_ci,
    plot_curves,
    plot_study,
    summary_row,
)
from ..bo.engine import BatchedBO, Member, float64_default
from ..bo.functions import NAMES, box_problem, get, make_phi
from ..bo.kernels import METHODS
from ..bo.prior import RankPrior
from ..config import settings as load_settings
from ..io import write_csv, write_json, write_npz
from ..parallel import make_executor, run_map
from ..progress import progress
from ..schema import PRIOR_METHODS, BOSettings
from .metrics import bo_metrics, write_metrics
from .plotdata import write_bo
from .stage import provenance
from .tracking import stage_run

log = logging.getLogger(__name__)
PARAMS = ("bench", "bo", "paths")
INFORMED = ("phi", "sum", "bak", "pibo", "bak_pibo")  # see φ (πBO through its prior)


def selected_methods(cfg: Any) -> list[str]:
    return list(cfg.bo.methods) if cfg.bo.method == "all" else [cfg.bo.method]


def run_benchmark(
    name: str,
    methods: list[str],
    runs: int,
    settings: BOSettings,
    seed: int,
    phi_variant: str = "exact",
    phi_kw: dict | None = None,
    desc: str = "",
) -> dict[str, Any]:
    """Best-so-far cost curves [runs, trials] per method for one benchmark and φ variant."""
    phi = make_phi(get(name), phi_variant, seed=seed, **(phi_kw or {}))
    objective, domain, transform, bench = box_problem(name, phi)
    bench_seed = int(np.random.SeedSequence([seed, NAMES.index(name)]).generate_state(1)[0])
    members = [Member(m, r, bench_seed) for m in methods for r in range(runs)]

    prior = None
    if any(m in PRIOR_METHODS for m in methods):  # πBO: π from the simulator's cost −f(φ(x)), ranked
        ref = SobolEngine(bench.dim, scramble=True, seed=bench_seed % 2**31).draw(
            settings.prior.reference, dtype=torch.float64
        )
        prior = RankPrior(lambda u: -bench.cost_from_phi(phi(transform.to_domain(u))), ref, settings.prior.kappa)
    engine = BatchedBO(objective, domain, transform, members, settings, prior=prior)
    with progress(
        total=settings.trials,
        desc=desc or f"bo {name}/{phi_variant}",
        unit="trial",
        leave=False,
        mininterval=1.0,
        position=1,
    ) as bar:
        res = engine.run(progress=lambda t: bar.update(1))
    best = (-res.best_so_far()).numpy()  # costs
    used = res.kernel_used
    out: dict[str, Any] = {
        "curves": {},
        "kernel_share": {},
        "seconds": res.seconds,
        "fallbacks": res.fallbacks,
        "seconds_per_trial": res.seconds_per_trial,
    }
    for m in methods:
        idx = [i for i, mem in enumerate(members) if mem.method == m]
        out["curves"][m] = best[idx] - bench.optimum
        if m == "bak":
            after = used[idx][:, settings.n_init :]
            out["kernel_share"][m] = float((after == "se").mean())
            out["bak_kernels"] = np.where(used[idx] == "se", 0, np.where(used[idx] == "phi", 1, -1)).astype(np.int8)
    return out


def run_bo_bench(cfg: Any) -> dict[str, Any]:
    """The stage (module docstring), in float64 (torch's default dtype is put back after)."""
    with float64_default():
        return _run_bo_bench(load_settings(cfg))


@dataclass(frozen=True)
class Unit:
    """One batched engine run of the stage: a benchmark, φ variant and methods (a work unit of the executor)."""

    name: str
    methods: tuple[str, ...]
    runs: int
    settings: dict
    seed: int
    variant: str = "exact"
    phi_kw: dict | None = None
    desc: str = ""

    def cost(self) -> int:
        """Rough relative cost (dimension × members): the executor starts the longest units first."""
        return get(self.name).dim * len(self.methods) * self.runs


def run_unit(u: Unit) -> dict[str, Any]:
    """:func:`run_benchmark` of one unit (in a worker process: float64, the settings validated again)."""
    with float64_default():
        s = BOSettings.model_validate(u.settings)
        return run_benchmark(u.name, list(u.methods), u.runs, s, u.seed, u.variant, u.phi_kw, u.desc)


def plan(cfg: Any) -> list[Unit]:
    """The stage's units: every benchmark of ``bench.names`` with ``bo.methods``, then the φ study's — its
    exact-φ curves only where the main runs lack them at the study's size, and every degraded variant's
    informed methods."""
    s, ps = BOSettings.of(cfg.bo), cfg.bo.phi_study
    methods, names = selected_methods(cfg), list(cfg.bench.names)
    units = [Unit(n, tuple(methods), cfg.bo.runs, s.to_dict(), cfg.bo.seed, desc=f"bo {n}") for n in names]
    if not ps.enabled:
        return units
    st = s.replace(trials=ps.trials).to_dict()
    covered = ps.runs <= cfg.bo.runs and ps.trials <= s.trials
    for name in ps.benchmarks:
        need = [m for m in ps.methods if not (covered and name in names and m in methods)]
        if need:
            units.append(Unit(name, tuple(need), ps.runs, st, cfg.bo.seed, desc=f"phi-study {name}/exact"))
        informed = tuple(m for m in ps.methods if m in INFORMED)
        for v in [v for v in ps.variants if v != "exact"]:
            kw = {"noise": ps.noise, "shift": ps.shift}
            units.append(Unit(name, informed, ps.runs, st, cfg.bo.seed, v, kw, desc=f"phi-study {name}/{v}"))
    return units


def run_units(cfg: Any, units: list[Unit]) -> list[dict[str, Any]]:
    """Every unit's result, in order, run by ``executor`` (the longest first)."""
    order = sorted(range(len(units)), key=lambda i: -units[i].cost())
    done = run_map(make_executor(cfg), run_unit, [units[i] for i in order], desc="bo_bench", unit="unit")
    out: list[dict[str, Any]] = [{}] * len(units)
    for i, r in zip(order, done):
        out[i] = r
    return out


def _run_bo_bench(cfg: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    settings = BOSettings.of(cfg.bo)
    names = list(cfg.bench.names)
    reports = Path(cfg.paths.reports) / "bo"
    data = Path(cfg.paths.data) / "bo"
    summary: dict[str, Any] = {}
    fallbacks: dict[str, int] = {}
    with stage_run("bo_bench", cfg, PARAMS) as run:
        units = plan(cfg)
        results = run_units(cfg, units)
        for r in results:
            for k, v in r["fallbacks"].items():
                fallbacks[k] = fallbacks.get(k, 0) + v
        main = {u.name: r["curves"] for u, r in zip(units[: len(names)], results)}
        for name, res in zip(names, results):
            summary[name] = {m: summary_row(c) for m, c in res["curves"].items()}
            if "bak" in res["kernel_share"]:
                summary[name]["bak"]["se_share"] = res["kernel_share"]["bak"]
            extra = {"bak_kernel": res["bak_kernels"]} if "bak_kernels" in res else {}  # 0 k_SE, 1 k_phi, -1 init
            write_npz(data / f"{name}.npz", **{m: c for m, c in res["curves"].items()}, **extra)
            write_bench_reports(reports, name, res["curves"], _engine(settings))
            _log_children(run, name, "exact", res["curves"])
            log.info("bo_bench %s: %.1f s (%.3f s per trial)", name, res["seconds"], res["seconds_per_trial"])
        study = _phi_study(cfg, main, units[len(names) :], results[len(names) :], run)
        if study:
            summary["phi_study"] = study
        summary["seconds"] = round(time.perf_counter() - t0, 2)
        summary["fallbacks"] = fallbacks
        summary["engine"] = settings.engine
        summary["provenance"] = provenance(cfg, PARAMS, {"bo.seed": cfg.bo.seed}, "float64")
        write_json(reports / "summary.json", summary)
        write_metrics(reports.parent, "bo_bench", bo_metrics(summary, names))
        run.log_metrics({"seconds": summary["seconds"], "fallbacks": float(sum(fallbacks.values()))})
        for name in names:
            run.log_metrics({f"{name}.{m}.final_mean": v["final_mean"] for m, v in summary[name].items()})
        run.log_artifact(reports, "bo")
    for name in names:
        log.info(
            "bo_bench %s: final mean regret %s",
            name,
            ", ".join(f"{m} {v['final_mean']:.3g}" for m, v in summary[name].items()),
        )
    return summary


def _engine(settings: BOSettings) -> str:
    return engine_label(settings.engine)


def write_bench_reports(reports: Path, name: str, curves: dict[str, np.ndarray], engine: str) -> None:
    """One benchmark's figure (mean best cost per trial, 95 % bands), curve CSV and DVC plot data."""
    runs = next(iter(curves.values())).shape[0]
    plot_curves(curve_stats(curves), bench_title(name, runs, engine), reports / f"{name}.png")
    write_csv(reports / f"{name}.csv", curve_rows(curves))
    write_bo(reports, name, curves)


def first_runs(
    data: Path, reports: Path, runs: int, methods: list[str] | None = None, engine: str = engine_label("fast")
) -> dict[str, Any]:
    """The reports of a suite's first ``runs`` runs from its raw curves (``data/bo/<bench>.npz``): the same
    figures, CSVs and ``summary.json`` as a run of that size.  Run r's generators come from (the benchmark's
    seed, r, the method) alone and the batched fit and acquisition are separable per member, so the first runs
    of a larger suite are the runs a smaller one makes (up to floating-point summation order; the φ study
    uses its main run's first runs the same way)."""
    summary: dict[str, Any] = {}
    for f in sorted(Path(data).glob("*.npz")):
        with np.load(f) as z:
            keys = [m for m in (methods or METHODS) if m in z.files]
            curves = {m: np.asarray(z[m][:runs]) for m in keys}
        if any(c.shape[0] < runs for c in curves.values()):
            raise ValueError(f"{f}: fewer than {runs} runs")
        summary[f.stem] = {m: summary_row(c) for m, c in curves.items()}
        write_bench_reports(Path(reports), f.stem, curves, engine)
    summary["source"] = {"data": str(data), "runs": runs}
    write_json(Path(reports) / "summary.json", summary)
    return summary


def _phi_study(cfg: Any, main: dict, units: list[Unit], results: list[dict], run) -> dict:
    """The φ study's summary, figure and CSV from its units' results (:func:`plan`) and the main runs."""
    ps = cfg.bo.phi_study
    if not ps.enabled:
        return {}
    runs, trials, methods = ps.runs, ps.trials, list(ps.methods)
    got = {(u.name, u.variant): r["curves"] for u, r in zip(units, results)}
    out: dict[str, Any] = {}
    panels: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    rows: list[dict[str, Any]] = []
    for name in ps.benchmarks:
        have = {m: c[:runs, :trials] for m, c in main.get(name, {}).items()}  # the main runs' first ones
        have.update(got.get((name, "exact"), {}))
        exact = {m: have[m] for m in methods}
        out[name] = {"exact": {m: summary_row(c) for m, c in exact.items()}}
        panels[(name, "exact")] = curve_stats(exact)
        rows += curve_rows(exact, bench=name, variant="exact")
        blind = {m: c for m, c in exact.items() if m not in INFORMED}  # se/random never see φ
        for v in [v for v in ps.variants if v != "exact"]:
            curves = {**blind, **got[(name, v)]}
            out[name][v] = {m: summary_row(c) for m, c in curves.items()}
            panels[(name, v)] = curve_stats(curves)
            rows += curve_rows(curves, bench=name, variant=v)
            _log_children(run, name, v, got[(name, v)])
    reports = Path(cfg.paths.reports) / "bo"
    write_csv(reports / "phi_study.csv", rows)
    plot_study(panels, reports / "phi_study.png", runs, _engine(BOSettings.of(cfg.bo)))
    return out


def _log_children(run, bench: str, variant: str, curves: dict[str, np.ndarray]) -> None:
    """A nested MLflow run per (bench, method, φ variant): mean best-so-far per trial and its CI."""
    if run.run is None:
        return
    # lazy: MLflow takes ~2 s to import; only tracked runs need it
    import mlflow

    for m, c in curves.items():
        mean, half = mean_ci(c)
        with mlflow.start_run(
            run_name=f"{bench}/{m}/{variant}",
            nested=True,
            tags={"bakgrasp.stage": "bo_bench", "bench": bench, "method": m, "phi_variant": variant},
        ):
            mlflow.log_params({"bench": bench, "method": m, "phi_variant": variant, "runs": c.shape[0]})
            # lazy: MLflow takes ~2 s to import; only tracked runs need it
            from mlflow.entities import Metric

            ts = int(time.time() * 1000)
            metrics = [Metric("best_so_far_mean", float(mean[t]), ts, t + 1) for t in range(len(mean))]
            metrics += [Metric("best_so_far_ci95", float(half[t]), ts, t + 1) for t in range(len(mean))]
            mlflow.MlflowClient().log_batch(mlflow.active_run().info.run_id, metrics=metrics)
            mlflow.log_metrics({"final_mean": float(mean[-1]), "final_ci95": float(half[-1])})
