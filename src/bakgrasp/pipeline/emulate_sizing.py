"""Sizing the study rerun's report draws from dev draws (#31, item 4).

Declared in ``emulate.study.primary`` before the sizing and the rerun: the primary hypothesis (``method``
against ``versus`` on per-unit success within the trials, the pair-level sign-flip test, ``alternative``,
``alpha``), the difference to detect (``delta``) and the power (``power``).  The sizing runs the first
``sizing_draws`` dev seeds on every pair — the emulate stage's units (:func:`.emulate.run_units`), top-10
and ``method`` (and ``versus`` when it is ``random``) only, into ``data/emulate_sizing/`` — fits the paired
power model (:func:`~bakgrasp.emulate.clustered.fit_paired_model`: the versus method's pair and draw
spread on the logit scale, and how the method's difference from it spreads by pair and by draw) and finds
the fewest draws whose simulated power reaches ``power`` under the declared test
(:func:`~bakgrasp.emulate.clustered.draws_for_power`).  The report draws are ``report_seeds_from`` and the
next ones, that many; the measured seconds per unit give the rerun's expected wall time here.

Report: ``reports/emulate_study/sizing.json`` (the model, the power at every number of draws tried, the
draws, the report seeds, the dev units' rates, provenance)::

    python -m bakgrasp.pipeline.emulate_sizing --params params.yaml
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from ..config import load_params, settings
from ..emulate import clustered
from ..emulate.study import first_successes
from ..io import write_json
from .emulate import PARAMS, run_units
from .stage import provenance

log = logging.getLogger(__name__)
KEYS = ("emulate.study.primary",)
CODE = ("pipeline/emulate_sizing.py",)
SIMS, MAX_DRAWS, SEED = 400, 64, 2018  # simulated studies per number of draws; the largest design tried


def sizing_config(base: Any) -> Any:
    """``base`` drawing its scenes from the first ``sizing_draws`` dev seeds, with top-10 and the primary
    hypothesis's methods only (a new params mapping)."""
    d = OmegaConf.to_container(base, resolve=True)
    study = d["emulate"]["study"]
    primary = study["primary"]
    study["dev_seeds"] = study["dev_seeds"][: primary["sizing_draws"]]
    study["seeds"] = "dev"
    d["emulate"]["experiments"]["methods"] = [primary["method"], *(["random"] if primary["versus"] == "random" else [])]
    return OmegaConf.create(d)


def size(rate: dict[str, Any], pairs: list[str], runs: int, pr: Any, sims: int = SIMS) -> dict[str, Any]:
    """The paired model on the dev units and the fewest draws reaching the declared power."""
    model = clustered.fit_paired_model(rate[pr.versus], rate[pr.method], pairs, runs)
    n_pairs = len(set(pairs))
    draws, tried = clustered.draws_for_power(
        model, n_pairs, runs, pr.delta, pr.power, pr.alpha, pr.alternative, MAX_DRAWS, sims, SEED
    )
    return {
        "model": {k: round(v, 4) for k, v in model.items()},
        "pairs": n_pairs,
        "power_by_draws": [[n, round(p, 4)] for n, p in tried],
        "draws": draws,
        "report_seeds": None if draws is None else list(range(pr.report_seeds_from, pr.report_seeds_from + draws)),
    }


def run_sizing(base: Any) -> dict[str, Any]:
    cfg = settings(sizing_config(base))
    pr, ex = cfg.emulate.study.primary, cfg.emulate.experiments
    t0 = time.perf_counter()
    results, _, _ = run_units(cfg, Path(cfg.paths.data) / "emulate_sizing", desc="sizing", keys=KEYS, code=CODE)
    wall = time.perf_counter() - t0
    methods = ["topk", *ex.methods]
    rate = {m: (v > 0).mean(axis=1) for m, v in first_successes(results, methods).items()}
    pairs = [k.split("/", 1)[1] for k in results]
    out = {
        "declaration": OmegaConf.to_container(base.emulate.study.primary, resolve=True),
        "dev_seeds": list(cfg.emulate.study.dev_seeds),
        "runs": ex.runs,
        "trials": ex.trials,
        "test": "pair-level sign-flip over the pairs' mean differences in per-unit success within the trials",
        "simulation": {"sims": SIMS, "max_draws": MAX_DRAWS, "seed": SEED},
        **size(rate, pairs, ex.runs, pr),
        "success": {m: round(float(r.mean()), 4) for m, r in rate.items()},
        "units": {k: {m: round(float(rate[m][i]), 4) for m in methods} for i, k in enumerate(results)},
        "wall_seconds": round(wall, 1),
        "provenance": provenance(cfg, (*PARAMS, *KEYS), list(results), "float32"),
    }
    write_json(Path(cfg.paths.reports) / "emulate_study" / "sizing.json", out)
    return out


def main() -> None:
    prog = "python -m bakgrasp.pipeline.emulate_sizing"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = run_sizing(load_params(a.params))
    log.info(
        "sizing: %s draws for power %.2f at delta %.2f (model %s); report seeds %s; dev success %s",
        res["draws"],
        res["declaration"]["power"],
        res["declaration"]["delta"],
        res["model"],
        res["report_seeds"],
        res["success"],
    )


if __name__ == "__main__":
    main()
