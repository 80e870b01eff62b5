"""The agreement ladder (#31): its sampling and statistics on constructed outcomes with known answers, the
gripper-alone execution in the cell, and a tiny run end to end (resume, dev draws only, provenance)."""

import csv
import json

import numpy as np
import pytest
import torch

from bakgrasp.config import compose, defaults
from bakgrasp.emulate import ladder
from bakgrasp.emulate.cell import SUCCESS
from bakgrasp.model import TOGCNN, save_model
from bakgrasp.pipeline.emulate_fidelity import run_fidelity

from .conftest import part_top_grasp
from .test_stage import TINY, TINY_META


def test_stratified_draws_the_same_number_from_every_rank_bin():
    rng = np.random.default_rng(0)
    picks = ladder.stratified(100, 20, 10, rng)
    assert len(picks) == 20 and len(set(picks)) == 20 and np.all(np.diff(picks) > 0)
    assert np.bincount(picks // 10, minlength=10).tolist() == [2] * 10
    small = ladder.stratified(7, 20, 10, np.random.default_rng(1))  # fewer than asked: all of them
    assert small.tolist() == list(range(7))
    uneven = ladder.stratified(1000, 25, 10, np.random.default_rng(2))  # the remainder to the first bins
    assert np.bincount(uneven // 100, minlength=10).tolist() == [3] * 5 + [2] * 5


def _units(n_units, per, p_of_rank, rng, shift=0.0):
    """Constructed unit outcomes: success ~ Bernoulli(p(rank_frac) + a unit effect ``shift``·N(0, 1))."""
    frac = np.tile(np.linspace(0, 1, per), n_units)
    unit = np.repeat(np.arange(n_units), per)
    effect = shift * rng.standard_normal(n_units)[unit]
    ok = rng.random(len(frac)) < np.clip(p_of_rank(frac) + effect, 0.01, 0.99)
    return ok, frac, unit


def test_rank_trend_finds_a_known_slope_and_its_sign():
    rng = np.random.default_rng(3)
    ok, frac, unit = _units(30, 40, lambda f: 0.2 + 0.5 * f, rng)  # the favourites fail: the paradox
    up = ladder.rank_trend(ok, frac, unit)
    assert up["ci"][0] > 0 and up["p"] < 0.01
    # logit(0.7) − logit(0.2) = 2.23 is the slope on the rank fraction's [0, 1]
    assert up["ci"][0] < 2.23 < up["ci"][1]
    ok, frac, unit = _units(30, 40, lambda f: 0.6 - 0.4 * f, rng)
    assert ladder.rank_trend(ok, frac, unit)["ci"][1] < 0
    ok, frac, unit = _units(30, 40, lambda f: 0.4 + 0 * f, rng)
    flat = ladder.rank_trend(ok, frac, unit)
    assert flat["ci"][0] < 0 < flat["ci"][1]


def test_rank_trend_intervals_widen_when_outcomes_cluster_by_unit():
    """Units sharing an effect carry less information than independent candidates: the cluster-robust
    interval of the slope is wider than the one that treats every candidate as independent."""
    import statsmodels.api as sm

    rng = np.random.default_rng(4)
    frac = np.tile(np.linspace(0, 1, 40), 20)
    unit = np.repeat(np.arange(20), 40)
    # the unit's whole ranking leans one way or the other: rank effects cluster by unit
    lean = rng.choice([-1.5, 1.5], 20)[unit]
    ok = rng.random(len(frac)) < 1 / (1 + np.exp(-(lean * (frac - 0.5))))
    got = ladder.rank_trend(ok, frac, unit)
    naive = sm.GLM(ok.astype(float), sm.add_constant(frac), family=sm.families.Binomial()).fit().conf_int()[1]
    assert got["ci"][1] - got["ci"][0] > 1.5 * (naive[1] - naive[0])


def test_agreement_counts_gained_lost_and_kappa():
    prev = np.array([4, 4, 4, 1, 1, 0, 2, 3], dtype=float)
    cur = np.array([4, 1, 4, 4, 1, 0, 2, 2.5], dtype=float)
    a = ladder.agreement(prev, cur)
    assert a["gained"] == 1 and a["lost"] == 1 and a["same_success"] == 0.75
    # success 3/8 before and after, 2 agree as successes: p_o = 0.75, p_e = (3·3 + 5·5)/64 → κ = 7/15
    assert a["kappa"] == pytest.approx(7 / 15, abs=1e-4)
    conf = np.array(a["confusion"])
    assert conf.sum() == 8 and conf[4, 4] == 2 and conf[4, 1] == 1 and conf[1, 4] == 1 and conf[3, 2] == 1
    assert ladder.agreement(prev, prev)["same_success"] == 1.0


def test_summarise_names_the_first_rung_where_the_favourites_fail():
    """Constructed: flat success on the dataset and gripper rungs, rising with rank from the cell rung on."""
    rng = np.random.default_rng(5)
    units = {}
    for u in range(24):
        cands = []
        for r in range(40):
            frac = r / 39
            flat = float(4.0 if rng.random() < 0.5 else 1.0)
            up = float(4.0 if rng.random() < 0.15 + 0.6 * frac else 1.0)
            scores = {"dataset": flat, "gripper": flat, "cell": up, "perceived": up, "replaced": up}
            cands.append(
                {
                    "rank_frac": frac,
                    "rank_bin": min(r // 4, 9),
                    "standoff": [0.0, 0.02][r % 2],
                    "rungs": {g: {"score": s, "reason": "" if s == 4 else "never lifted"} for g, s in scores.items()},
                }
            )
        units[f"100/obj{u}/task"] = {"candidates": cands}
    m = ladder.summarise(ladder.Records.of(units), bins=10)
    assert m["paradox_rung"] == "cell" and m["units"] == 24 and m["candidates"] == 960
    r = m["rungs"]
    assert r["cell"]["vs_previous"]["same_success"] < 0.75 and r["gripper"]["vs_previous"]["same_success"] == 1.0
    assert r["cell"]["by_rank_bin"][0]["success"] < r["cell"]["by_rank_bin"][9]["success"]
    assert {k: v["n"] for k, v in r["dataset"]["by_standoff"].items()} == {"0–1 cm": 480, "1–2 cm": 0, "2–3 cm": 480}
    assert r["cell"]["classes"]["success"] + r["cell"]["classes"]["no lift"] == 960
    assert r["cell"]["reasons"]["no lift: never lifted"] == r["cell"]["classes"]["no lift"]
    json.dumps(m)  # the report is plain JSON


def test_the_gripper_alone_grasps_through_where_the_table_is_and_leaves_the_cell_as_it_was(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load()
    g = part_top_grasp(obj, rec, "handle", 0.0, 0.0)  # the fingertips would go through the table
    before = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert cell.execute(g, 0.0, "pound").score < 1.0  # no plan with the table there
    assert cell.execute(g, 0.0, "pound", alone=True).score == SUCCESS  # no table, no arm: it closes and lifts
    after = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert (after.score, after.rise) == (before.score, before.rise)  # table and gravity are back


def test_a_tiny_ladder_runs_on_a_dev_draw_resumes_and_records_its_provenance(tmp_path):
    data, reports = tmp_path / "data", tmp_path / "reports"
    torch.manual_seed(0)
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    over = [*TINY, "emulate.fidelity.candidates=4", "emulate.fidelity.bins=2"]
    cfg = compose([*over, f"paths.data={data}", f"paths.reports={reports}"])
    m = run_fidelity(cfg)
    unit = data / "emulate_fidelity" / "pairs" / "100" / "knife__cut.json"  # the quick profile's dev seed
    res = json.loads(unit.read_text())
    assert res["draw"] == 100 and len(res["candidates"]) == min(4, res["pool"])
    for c in res["candidates"]:
        assert set(c["rungs"]) == set(ladder.RUNGS)
        assert all(0.0 <= v["score"] <= 4.0 for v in c["rungs"].values())
        assert c["rank_bin"] == c["rank"] * 2 // res["pool"]
    rep = json.loads((reports / "emulate_fidelity" / "ladder.json").read_text())
    assert rep["draws"] == [100] and rep["units"] == 1 and rep["candidates"] == len(res["candidates"])
    assert rep["provenance"]["config_hash"] and rep["provenance"]["seeds"] == {"draws": [100]}
    assert (reports / "emulate_fidelity" / "ladder.png").stat().st_size > 10_000
    rows = list(csv.DictReader((reports / "emulate_fidelity" / "candidates.csv").open()))
    assert len(rows) == rep["candidates"] and rows[0]["unit"] == "100/knife/cut"
    assert [float(r["gripper_score"]) for r in rows] == [c["rungs"]["gripper"]["score"] for c in res["candidates"]]
    mtime = unit.stat().st_mtime_ns
    again = run_fidelity(compose([*over, f"paths.data={data}", f"paths.reports={reports}"]))
    assert unit.stat().st_mtime_ns == mtime and again["rungs"] == m["rungs"]  # resumed: the unit reused
    run_fidelity(compose([*over, "emulate.fidelity.bins=3", f"paths.data={data}", f"paths.reports={reports}"]))
    assert unit.stat().st_mtime_ns != mtime  # another declared sample: the unit is redone
