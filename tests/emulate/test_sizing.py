"""Sizing the study rerun from dev draws: the declared methods and seeds, and the draws the power needs."""

import numpy as np
import pytest

from bakgrasp.config import compose, defaults, settings
from bakgrasp.pipeline.emulate_sizing import size, sizing_config


def test_the_sizing_runs_dev_draws_of_the_primary_methods_only():
    base = compose(["profile=paper"])
    cfg = settings(sizing_config(base))
    pr = cfg.emulate.study.primary
    assert cfg.emulate.study.seeds == "dev"
    assert list(cfg.emulate.study.dev_seeds) == list(settings(base).emulate.study.dev_seeds[: pr.sizing_draws])
    assert set(cfg.emulate.study.dev_seeds).isdisjoint(cfg.emulate.study.report_seeds)
    assert list(cfg.emulate.experiments.methods) == [pr.method]  # top-10 always runs
    rnd = settings(sizing_config(compose(["profile=paper", "emulate.study.primary.versus=random"])))
    assert list(rnd.emulate.experiments.methods) == [pr.method, "random"]


def _rates(diff_by_pair, draws, runs, seed):
    rng = np.random.default_rng(seed)
    n = len(diff_by_pair)
    p1 = np.clip(0.5 + 0.1 * rng.standard_normal((n, draws)), 0.05, 0.95)
    p2 = np.clip(p1 + np.asarray(diff_by_pair)[:, None], 0, 1)
    a, b = rng.binomial(runs, p1) / runs, rng.binomial(runs, p2) / runs
    return {"topk": a.ravel(), "bak": b.ravel()}, [f"p{j}" for j in range(n) for _ in range(draws)]


def test_a_method_that_differs_by_pair_needs_more_draws_or_cannot_be_sized():
    """The same mean difference (0): agreeing on every pair, a few draws reach the power for 8 points;
    differing by ±0.3 pair by pair, the pairs' spread alone defeats a 16-pair sign-flip test."""
    pr = defaults().emulate.study.primary
    even, pairs = _rates([0.0] * 16, 4, 5, seed=1)
    got = size(even, pairs, 5, pr, sims=150)
    assert got["model"]["tau_effect"] == pytest.approx(0.0, abs=0.05)
    assert got["draws"] is not None and got["report_seeds"] == list(range(2000, 2000 + got["draws"]))
    assert dict(got["power_by_draws"])[got["draws"]] >= pr.power
    spread, pairs = _rates([0.3, -0.3] * 8, 4, 5, seed=1)
    far = size(spread, pairs, 5, pr, sims=100)
    assert far["model"]["tau_effect"] > 0.2
    assert far["draws"] is None or far["draws"] > got["draws"]


def test_a_tiny_sizing_runs_dev_draws_resumes_and_records_its_provenance(tmp_path):
    """One pair, one dev draw: the unit is written under data/emulate_sizing and reused on a rerun; one
    pair cannot reach any power with a sign-flip test (its smallest p is 1), and the report says so."""
    import json

    import torch

    from bakgrasp.model import TOGCNN, save_model
    from bakgrasp.pipeline.emulate_sizing import run_sizing

    from .test_stage import TINY, TINY_META

    data, reports = tmp_path / "data", tmp_path / "reports"
    torch.manual_seed(0)
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    over = [*TINY, "emulate.study.primary.sizing_draws=1", f"paths.data={data}", f"paths.reports={reports}"]
    out = run_sizing(compose(over))
    unit = data / "emulate_sizing" / "pairs" / "100" / "knife__cut.json"  # the quick profile's dev seed
    res = json.loads(unit.read_text())
    assert set(res["bo"]) == {"bak"} and len(res["topk"]) == 1  # top-10 and the primary method only
    rep = json.loads((reports / "emulate_study" / "sizing.json").read_text())
    assert rep["dev_seeds"] == [100] and list(rep["units"]) == ["100/knife/cut"]
    assert rep["pairs"] == 1 and rep["draws"] is None and rep["report_seeds"] is None
    assert rep["provenance"]["commit"] and rep["provenance"]["seeds"] == ["100/knife/cut"]
    mtime = unit.stat().st_mtime_ns
    assert run_sizing(compose(over))["units"] == out["units"] and unit.stat().st_mtime_ns == mtime


def test_the_paper_profile_declares_the_sized_report_draws(root):
    """The rerun's report draws are the committed sizing's, disjoint from the dev draws and the first study's."""
    import json

    sized = json.loads((root / "reports/paper/emulate_study/sizing.json").read_text())
    study = settings(compose(["profile=paper"])).emulate.study
    assert list(study.report_seeds) == sized["report_seeds"]
    assert sized["report_seeds"][0] == study.primary.report_seeds_from
    assert set(study.report_seeds).isdisjoint(study.dev_seeds) and set(study.report_seeds).isdisjoint(range(1000, 1012))
    assert dict(sized["power_by_draws"])[sized["draws"]] >= study.primary.power
