"""The train and evaluate stages on the tiny dataset: resume = uninterrupted, reports, metric arithmetic."""

import numpy as np
import pytest
import torch

from bakgrasp.io import read_json
from bakgrasp.learn.evaluate import max_f1, precision_at, suitability
from bakgrasp.learn.transfer import KS
from bakgrasp.pipeline import train as train_mod
from bakgrasp.pipeline.evaluate import run_evaluate
from bakgrasp.pipeline.train import run_train


def _weights(path):
    return torch.load(path, weights_only=True)["state_dict"]


def test_resume_from_a_checkpoint_gives_the_uninterrupted_weights(learn_cfg, tmp_path, monkeypatch):
    cfg = learn_cfg()
    rep = run_train(cfg)
    assert rep["epochs"] == 3 and rep["train_samples_per_s"] > 0 and rep["device"] == "cpu"
    full = _weights(tmp_path / "data" / "model" / "model.pt")
    ck = torch.load(tmp_path / "data" / "model" / "checkpoint.pt", weights_only=True)
    assert len(ck["state"]["history"]) == 3 and "val_zeta_accuracy" in ck["state"]["history"][0]
    # again from scratch, interrupted after epoch 1 (its checkpoint written), then resumed
    for f in (tmp_path / "data" / "model").iterdir():
        f.unlink()

    def stop(epoch):
        if epoch == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "_after_epoch", stop)
    with pytest.raises(KeyboardInterrupt):
        run_train(cfg)
    assert not (tmp_path / "data" / "model" / "model.pt").exists()
    assert torch.load(tmp_path / "data" / "model" / "checkpoint.pt", weights_only=True)["state"]["epoch"] == 2
    monkeypatch.setattr(train_mod, "_after_epoch", lambda epoch: None)
    run_train(cfg)
    resumed = _weights(tmp_path / "data" / "model" / "model.pt")
    for k in full:
        assert torch.equal(full[k], resumed[k]), k
    # other training params do not resume the old checkpoint
    other = run_train(learn_cfg("train.lr=0.01"))
    assert other["epochs"] == 3
    assert any(not torch.equal(full[k], v) for k, v in _weights(tmp_path / "data" / "model" / "model.pt").items())
    # nor does another epoch count (the cosine schedule's length): the model and report follow it
    run_train(cfg)
    shorter = run_train(learn_cfg("train.epochs=2"))
    assert (
        shorter["epochs"] == 2
        and len(torch.load(tmp_path / "data" / "model" / "checkpoint.pt", weights_only=True)["state"]["history"]) == 2
    )
    assert any(not torch.equal(full[k], v) for k, v in _weights(tmp_path / "data" / "model" / "model.pt").items())


def test_evaluate_writes_the_table_curves_and_figures(learn_cfg, tmp_path):
    cfg = learn_cfg()
    run_train(cfg)
    res = run_evaluate(cfg)
    saved = read_json(tmp_path / "reports" / "synthetic_eval.json")
    assert set(saved["task"]) >= {"handover", "pound", "pour", "cut", "overall", "mean"}
    for t in ("handover", "overall"):
        assert 0.0 <= saved["task"][t]["maxF1"] <= 1.0 and 0.0 <= saved["task"][t]["MAP"] <= 1.0
    for x in ("xi1", "xi2", "xi3"):
        assert 0.0 <= saved["stability"][x]["RMSE"] <= 1.0 and "P@100" in saved["stability"][x]
    assert saved["test"]["objects"] == 3 and res["task"]["overall"] == saved["task"]["overall"]
    md = (tmp_path / "reports" / "synthetic_eval.md").read_text()
    assert "| **overall** |" in md and "0.909" in md
    for f in ("pr_curves.png", "objects.png"):
        assert (tmp_path / "reports" / "eval" / f).stat().st_size > 5000
    # what DVC compares: metrics without timings, data plots a line per task / per loss term
    m_train = read_json(tmp_path / "reports" / "metrics" / "train.json")
    m_eval = read_json(tmp_path / "reports" / "metrics" / "evaluate.json")
    assert 0.0 <= m_train["validation"]["MAP"] <= 1.0 and "seconds" not in m_train and "device" not in m_train
    assert m_eval["task"]["overall"]["AP"] == round(saved["task"]["overall"]["MAP"], 4)
    import csv

    pr = list(csv.DictReader(open(tmp_path / "reports" / "plots" / "pr.csv")))
    assert len(pr) == 101 and {"recall", "handover", "overall"} <= set(pr[0])
    prec = np.array([float(r["overall"]) for r in pr])
    assert np.all(np.diff(prec) <= 1e-12) and prec[0] <= 1.0  # interpolated precision never rises with recall
    live = tmp_path / "reports" / "train_live" / "plots" / "metrics"  # dvclive's layout, step = epoch
    history = torch.load(tmp_path / "data" / "model" / "checkpoint.pt", weights_only=True)["state"]["history"]
    for name in ("train_loss", "val_loss"):
        rows = list(csv.DictReader(open(live / f"{name}.tsv"), delimiter="\t"))
        assert [int(r["step"]) for r in rows] == [0, 1, 2]
        assert [float(r[name]) for r in rows] == pytest.approx([h[name] for h in history])


def test_metrics_match_hand_computed_values():
    y = np.array([1, 0, 1, 1, 0, 0])
    s = np.array([0.9, 0.8, 0.7, 0.3, 0.2, 0.1])
    # thresholds: 0.9 → P 1 R 1/3 F .5; 0.8 → P .5 R 1/3; 0.7 → P 2/3 R 2/3 F 2/3; 0.3 → P 3/4 R 1 F 6/7
    assert max_f1(y, s) == pytest.approx(6 / 7)
    # AP = Σ (R_k − R_{k−1}) P_k = 1/3·1 + 1/3·2/3 + 1/3·3/4
    assert suitability(y, s)["MAP"] == pytest.approx((1 + 2 / 3 + 3 / 4) / 3)
    assert suitability(np.ones(3), np.ones(3))["maxF1"] is None  # undefined: null in the JSON report
    # P@k: relevant = grasp (outcome 3) with ξ ≥ the median of the object's grasps (here 0.5)
    true = np.array([0.9, 0.5, 0.1, 0.0, 0.7, 0.2])
    outcome = np.array([3, 3, 3, 1, 3, 3])
    pred = np.array([0.1, 0.9, 0.8, 0.95, 0.3, 0.2])
    zeta_hat = np.array([0.9, 0.9, 0.9, 0.9, 0.1, 0.9])  # grasp 4 not task-appropriate
    p, chance = precision_at(2, pred, true, outcome, zeta_hat)
    # candidates 0,1,2,3,5; top-2 by prediction: 3 (not a grasp), 1 (ξ .5 ≥ median .5) → 1/2
    assert p == pytest.approx(0.5)
    assert chance == pytest.approx(2 / 5)  # relevant candidates: 0, 1
    assert precision_at(2, pred, true, outcome, np.zeros(6)) is None


def test_evaluate_reports_chance_baseline_intervals_novelty_and_the_perceived_set(learn_cfg, tmp_path, dataset):
    import shutil

    cfg = learn_cfg("evaluate.bootstrap=100")
    run_train(cfg)
    saved = run_evaluate(cfg)
    assert saved["protocol"] == "objects" and 0 < saved["novelty"]["iou_median"] <= 1
    for t, v in saved["task"].items():
        if t == "mean":
            continue
        assert set(v) >= {"ci95", "chance", "baseline"} and 0 <= v["chance"]["prevalence"] <= 1
        if v["ci95"]["MAP"] is not None:
            assert v["ci95"]["MAP"][0] <= v["MAP"] <= v["ci95"]["MAP"][1]
    for x in ("xi1", "xi2", "xi3"):
        assert set(saved["stability"][x]["ci95"]) >= {"RMSE"} and saved["stability"][x]["baseline"]["RMSE"] >= 0
    # every baseline on every judged metric, with the verdict against all of them
    names = ["network", "nearest", "grasp_knn", "local_knn"]
    judged = [saved["task"]["overall"]["compare"][m] for m in ("maxF1", "MAP")]
    judged += [saved["stability"][x]["compare"]["RMSE"] for x in ("xi1", "xi2", "xi3")]
    judged += [saved["ranking"][k] for k in ("spearman_xi2", "top10_precision")]
    for c in judged:
        assert list(c["values"]) == names and set(c["diff_ci95"]) == set(names[1:])
        assert c["verdict"] in ("ahead", "behind", "no difference shown") and c["best_baseline"] in names[1:]
    assert (
        saved["stability"]["xi1"]["compare"]["RMSE"]["values"]["network"]["value"] == saved["stability"]["xi1"]["RMSE"]
    )
    assert (
        saved["task"]["overall"]["compare"]["MAP"]["values"]["nearest"]["value"]
        == saved["task"]["overall"]["baseline"]["MAP"]
    )
    for b in ("grasp_knn", "local_knn"):
        assert {g["k"] for g in saved["baselines"][b]["grid"]} == set(KS)
    assert 0 <= saved["ranking"]["top10_precision"]["chance"] <= 1
    text = (tmp_path / "reports" / "synthetic_eval.md").read_text()
    assert "## The network against the baselines" in text and "| ξ2 RMSE |" in text
    shutil.copytree(dataset / "data" / "objects", tmp_path / "data" / "objects")
    per = run_evaluate(learn_cfg("evaluate.bootstrap=100", "evaluate.views=perceived"))
    assert (
        per["protocol"].startswith("perceived") and per["perceived"]["objects"] + len(per["perceived"]["failed"]) == 3
    )
    assert "overall" in per["task"] and 0 <= per["task"]["overall"]["MAP"] <= 1
