"""A full tiny run of the emulate stage on one pair, twice: same seed, same report."""

import csv
import json
import re

import numpy as np
import torch

from bakgrasp.config import compose, defaults
from bakgrasp.model import TOGCNN, save_model
from bakgrasp.pipeline.emulate import run_emulate

TINY = [
    "emulate.pairs=[knife/cut]",
    "emulate.experiments.runs=1",
    "emulate.experiments.trials=5",
    "emulate.experiments.methods=[se,phi,bak,random,pibo]",
    "emulate.experiments.topk=3",
    "grasp.points=40",
    "emulate.snapshots=1",
    "tracking.enabled=false",
    "bo.fit.steps_first=10",
    "bo.acq_opt.raw_samples=32",
    "bo.acq_opt.steps=2",
]

TINY_META = {"grasp": defaults(["grasp.points=40"]).grasp.to_dict(), "params_hash": "tiny"}


def _run(tmp_path, name):
    data, reports = tmp_path / name / "data", tmp_path / name / "reports"
    torch.manual_seed(0)
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    cfg = compose([*TINY, f"paths.data={data}", f"paths.reports={reports}"])
    summary = run_emulate(cfg)
    return summary, data, reports


def test_tiny_emulate_run_on_one_pair(tmp_path):
    s1, data, reports = _run(tmp_path, "a")
    rep = json.loads((reports / "emulate.json").read_text())
    unit = "0/knife/cut"  # draw (the quick profile's report seed) / object / task
    assert set(rep["topk"]) == {unit} and len(rep["topk"][unit]) == 1 and 1 <= len(rep["topk"][unit][0]) <= 3
    assert set(rep["bo"][unit]) == {"se", "phi", "bak", "random", "pibo"}
    assert all(len(v) == 5 for v in rep["bo"][unit].values())
    assert set(rep["success_rate"]) == {"topk", "se", "phi", "bak", "random", "pibo"}
    for curve in rep["bo"][unit].values():  # best so far never decreases, scores within 0–4
        assert all(0.0 <= a <= b <= 4.0 for a, b in zip(curve, curve[1:]))
    md = (reports / "emulate" / "topk.md").read_text()
    assert md.count("| 0 | knife | cut |") == 2  # its row of the top-10 table and of the per-pair BO table
    assert re.search(r"\| 0 \| knife \| cut \| [01]/1( \| [01]/1){5} \|", md)  # 1 run per method
    assert (reports / "emulate" / "bo_curves.png").stat().st_size > 1000
    assert len(list((reports / "emulate" / "snapshots").glob("*.png"))) <= 1
    assert rep["perception_seconds"]["mean"] > 0
    study = json.loads((reports / "emulate" / "summary.json").read_text())
    assert study["seeds"] == "report" and study["draws"] == [0] and study["dev_seeds"] == [100]
    assert study["units"] == 1 and set(study["methods"]) == {"topk", "se", "phi", "bak", "random", "pibo"}
    assert set(study["methods"]["bak"]) >= {"success", "success_ci95", "trials_to_success", "vs_topk", "vs_random"}
    assert study["provenance"]["config_hash"] and study["provenance"]["seeds"] == {"draws": [0]}
    assert rep["provenance"] == study["provenance"]  # emulate.json and the study's summary: one run
    rows = list(csv.DictReader((reports / "emulate" / "units.csv").open()))  # the per-unit results
    assert {(r["unit"], r["method"], r["run"]) for r in rows} == {(unit, m, "0") for m in study["methods"]}
    assert all(r["first_success"] == "0" or float(r["best"]) >= 4 for r in rows)
    # a rerun reuses the unit's file (resume) and a fresh run with the same seed gives the same report
    pair = data / "emulate" / "pairs" / "0" / "knife__cut.json"
    # the unit's BO traces: per trial the kernel, the grasp and its score, agreeing with the curves
    res = json.loads(pair.read_text())
    assert res["draw"] == 0 and res["variant"] == "chef" and res["novelty"] is None  # no shards here
    for m, runs in res["bo_trace"].items():
        for tr, best in zip(runs, res["bo"][m]):
            assert len(tr["score"]) == len(tr["grasp"]) == len(tr["kernel"]) == len(best) == 5
            np.testing.assert_allclose(np.maximum.accumulate(tr["score"]), best)
            assert tr["kernel"][:3] == ["init"] * 3
            assert set(tr["kernel"][3:]) <= ({"random"} if m == "random" else {"se", "phi", "tie"})
            assert m not in ("se", "pibo") or set(tr["kernel"][3:]) <= {"se", "tie"}
    mtime = pair.stat().st_mtime_ns
    run_emulate(compose([*TINY, f"paths.data={data}", f"paths.reports={reports}"]))
    assert pair.stat().st_mtime_ns == mtime
    torch.manual_seed(1)  # other weights, the same metadata: the unit is redone, not reused
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    run_emulate(compose([*TINY, f"paths.data={data}", f"paths.reports={reports}"]))
    assert pair.stat().st_mtime_ns != mtime
    torch.manual_seed(0)
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    s2, _, _ = _run(tmp_path, "b")
    strip = lambda s: {k: v for k, v in s.items() if k != "perception_seconds"}  # noqa: E731 — timings differ
    assert strip(s1) == strip(s2)


def test_bad_emulate_config_names_the_key():
    import pytest

    from bakgrasp.config import ConfigError, settings
    from bakgrasp.pipeline.emulate import stage_settings

    with pytest.raises(ConfigError, match="unknown object 'teapot'"):
        settings(compose(["emulate.pairs=[teapot/pour]"]))
    with pytest.raises(ConfigError, match="pairs mug with handover, pour"):
        settings(compose(["emulate.pairs=[mug/cut]"]))
    with pytest.raises(ConfigError, match=r"emulate.cell.armbase: unknown key"):
        settings(compose(["+emulate.cell.armbase=[0,0,0]"]))
    st = stage_settings(settings(compose([])))
    assert st["pairs"] == [("red_screwdriver", "screw"), ("red_hammer", "pound"), ("mug", "handover")]
    assert st["experiments"].runs == 2 and st["experiments"].trials == 10


def test_pair_result_does_not_depend_on_the_pairs_before_it(tmp_path):
    """A fresh cell per pair: knife/cut alone equals knife/cut after pen/handover (a resumed run = a full one)."""
    torch.manual_seed(0)
    blob = tmp_path / "model.pt"
    save_model(blob, TOGCNN(defaults().model), TINY_META)
    out = {}
    for name, pairs in (("alone", "[knife/cut]"), ("after", "[pen/handover,knife/cut]")):
        data = tmp_path / name / "data"
        (data / "model").mkdir(parents=True)
        (data / "model" / "model.pt").write_bytes(blob.read_bytes())
        cfg = compose([*TINY, f"emulate.pairs={pairs}", f"paths.data={data}", f"paths.reports={tmp_path / name / 'r'}"])
        out[name] = run_emulate(cfg)
    assert out["alone"]["topk"]["0/knife/cut"] == out["after"]["topk"]["0/knife/cut"]
    assert out["alone"]["bo"]["0/knife/cut"] == out["after"]["bo"]["0/knife/cut"]
