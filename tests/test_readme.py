"""README's and docs/results.md's figures are the committed reports': every generated block equals what the
reports give."""

import json
import shutil
import subprocess
import sys

from bakgrasp.pipeline import readme


def test_readme_matches_the_committed_reports(root):
    """The committed pages against the committed reports (``git archive HEAD``): a user's own ``make repro``
    rewrites reports/ in the working tree and must not fail this."""
    with readme.committed_tree(root) as snap:
        blocks = 0
        for page in readme.PAGES:
            text = (snap / page).read_text(encoding="utf-8")
            blocks += len(readme.BLOCK.findall(text))
            assert readme.render(text, snap) == text, f"{page} drifted from reports/: run `make readme`, commit"
        assert blocks >= 14


def test_readme_is_a_front_page(root):
    """README stays one front page (≤ 250 lines) with the generated summary; the full results live in
    docs/results.md, and every page README links to exists."""
    import re

    text = (root / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    assert "<!-- BEGIN generated: summary -->" in text
    for link in re.findall(r"\]\(((?:docs/)?[\w.-]+\.md)(?:#[\w-]+)?\)", text):
        assert (root / link).is_file(), link


def test_the_check_ignores_reports_a_repro_rewrote(root, tmp_path, clean_env):
    """A clone whose working-tree report moved (another machine's repro) still passes the committed check."""
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", "--depth", "1", f"file://{root}", str(clone)], check=True, env=clean_env)
    ev = clone / "reports" / "synthetic_eval.json"
    data = json.loads(ev.read_text())
    data["task"]["overall"]["MAP"] = 0.111
    ev.write_text(json.dumps(data))
    with readme.committed_tree(clone) as snap:
        text = (snap / "docs" / "results.md").read_text(encoding="utf-8")
        assert "**0.111" not in text and readme.render(text, snap) == text
    assert "**0.111" in readme.render((clone / "docs" / "results.md").read_text(encoding="utf-8"), clone)


def test_a_changed_report_number_fails_the_check(root, tmp_path, clean_env):
    for page in readme.PAGES:
        (tmp_path / page).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(root / page, tmp_path / page)
    shutil.copytree(root / "reports", tmp_path / "reports")
    ev = tmp_path / "reports" / "synthetic_eval.json"
    data = json.loads(ev.read_text())
    data["task"]["overall"]["MAP"] = 0.123
    ev.write_text(json.dumps(data))
    r = subprocess.run(
        [sys.executable, "-m", "bakgrasp.pipeline.readme", "--check", "--root", str(tmp_path)],
        capture_output=True,
        text=True,
        env=clean_env,
    )
    assert r.returncode == 1 and "**0.123" in r.stdout and "make readme" in r.stderr
    assert (
        subprocess.run(
            [sys.executable, "-m", "bakgrasp.pipeline.readme", "--root", str(tmp_path)],
            env=clean_env,
            capture_output=True,
        ).returncode
        == 0
    )
    assert "**0.123" in (tmp_path / "docs" / "results.md").read_text()
    assert "| 0.123 [" in (tmp_path / "README.md").read_text()  # the summary's quick-profile row


def test_the_emulation_study_table_agrees_with_the_stage_report(root):
    """The study's per-method success (summary.json) is the stage's success rate over the same unit-runs."""
    for study in (root / readme.STUDY, root / readme.STUDY_FIRST):  # the rerun and the first study
        summary = json.loads((study / "summary.json").read_text())
        rep = json.loads((study / "emulate.json").read_text())
        assert summary["units"] == rep["pairs"] and set(summary["draws"]).isdisjoint(summary["dev_seeds"])
        for m, rate in rep["success_rate"].items():
            assert abs(summary["methods"][m]["success"] - rate) < 1e-4, (study, m)


def _write_curves(path, curves):
    """A benchmark CSV as the stage writes it: method, trial, mean, lo, hi (half-width 0.1)."""
    rows = ["method,trial,mean,lo,hi"] + [
        f"{m},{t},{v},{v - 0.1},{v + 0.1}" for m, c in curves.items() for t, v in enumerate(c, start=1)
    ]
    path.write_text("\n".join(rows) + "\n")


def test_the_bo_claim_rules_read_the_curves(tmp_path):
    """The 10-D Ackley rules on constructed curves: BAK below every other kernel at trial 100 holds, and
    stops holding when SE ends lower; k_φ/k_sum flat after trial 50 with SE below them holds."""
    folder = tmp_path / "suite"
    folder.mkdir()
    flat = [6.0] * 100
    curves = {
        "random": [12.0] * 100,
        "se": [8.0] * 50 + [4.0] * 50,
        "phi": flat,
        "sum": flat,
        "bak": [7.0] * 50 + [3.0] * 50,
    }
    _write_curves(folder / "ackley10d.csv", curves)
    rules = readme.bo_claims(tmp_path, "suite")
    assert set(rules) == {k for k, v in readme.BO_CLAIMS.items() if v[1] == "ackley10d"}
    assert all(rules.values())
    curves["se"] = [8.0] * 50 + [2.0] * 50
    _write_curves(folder / "ackley10d.csv", curves)
    rules = readme.bo_claims(tmp_path, "suite")
    assert not rules["10-D Ackley: BAK ends below SE, k_φ and k_sum"]
    assert rules["10-D Ackley: k_φ and k_sum stagnate after trial 50 (< 10 % gain) and SE ends below them"]
    assert readme._level_vs((2.0, 0.1), (3.0, 0.1)) == "lower" and readme._level_vs((2.9, 0.1), (3.0, 0.1)) == "level"


def _cmp(net, base, diff, verdict):
    return {
        "values": {"network": {"value": net, "ci95": None}, "grasp_knn": {"value": base, "ci95": None}},
        "best_baseline": "grasp_knn",
        "diff_ci95": {"grasp_knn": diff},
        "verdict": verdict,
    }


def test_the_learned_prior_goals_follow_the_verdicts():
    ahead = _cmp(0.1, 0.2, [-0.15, -0.05], "ahead")
    ev = {
        "task": {"overall": {"compare": {"maxF1": _cmp(0.95, 0.94, [-0.01, 0.03], "no difference shown")}}},
        "stability": {x: {"RMSE": 0.14, "compare": {"RMSE": ahead}} for x in ("xi1", "xi2", "xi3")},
    }
    assert [ok for _, ok in readme.protocol_goals("objects", ev)] == [True, True, True]
    ev["stability"]["xi2"] = {"RMSE": 0.16, "compare": {"RMSE": _cmp(0.16, 0.15, [-0.01, 0.02], "no difference shown")}}
    assert [ok for _, ok in readme.protocol_goals("variants", ev)] == [False, True, False]
    cats = {t: {"compare": {"maxF1": _cmp(0.9, 0.8, [0.05, 0.15], "ahead")}} for t in ("handover", "cut", "pour")}
    cats["support"] = {"compare": {"maxF1": _cmp(0.7, 0.8, [-0.15, -0.05], "behind")}}
    assert not readme.protocol_goals("categories", {"task": cats})[0][1]
    cats["support"]["compare"]["maxF1"]["verdict"] = "ahead"
    assert readme.protocol_goals("categories", {"task": cats})[0][1]
    table = readme.verdict_table({**ev, "task": {**ev["task"], **cats}})
    assert any(r.startswith("| ξ1 RMSE | 0.100 | 0.200 (grasp_knn) | [-0.150, -0.050] | ahead |") for r in table)


def test_a_network_candidate_is_kept_only_below_the_reference_validation_loss(tmp_path):
    def put(name, loss, reference=False):
        d = tmp_path / "reports/paper/learn/tried" / name
        d.mkdir(parents=True)
        ch = {"name": name, "change": f"change {name}", "overrides": [], "command": f"make {name}"}
        (d / "change.json").write_text(json.dumps({**ch, **({"reference": True} if reference else {})}))
        tr = {
            "epochs": 40,
            "best_epoch": 30,
            "best_val_loss": loss,
            "seconds": 600.0,
            "val_objects": 9,
            "validation": {"maxF1": 0.9, "RMSE_xi2": 0.2},
        }
        (d / "train.json").write_text(json.dumps(tr))

    assert readme.tried_rows(tmp_path) == []
    put("a_worse", 0.21)
    assert readme.tried_rows(tmp_path) == []  # no reference: no verdict
    put("z_before", 0.20, reference=True)
    put("b_better", 0.19)
    rows = readme.tried_rows(tmp_path)
    assert [(r[0], r[3]) for r in rows] == [("z_before", None), ("a_worse", False), ("b_better", True)]
    page = readme.learn_tried(tmp_path)
    assert "| b_better | change b_better | 40 (30) | 0.1900 |" in page and "**yes**" in page


def test_the_branin_rules_answer_the_question_from_the_curves(tmp_path):
    """BRANIN_CLAIMS on constructed curves (half-widths 0.1): where k_φ is ahead of SE at s = 0.5 and BAK with
    it, BAK keeps the gain; where k_φ ends behind SE at s = 0 and BAK level with SE, BAK avoids the loss; and
    each answer turns when BAK's curve does."""
    folder = tmp_path / readme.PAPER_BO
    folder.mkdir(parents=True)
    assert readme.branin_verdict(tmp_path) is None
    helps = {"se": [1.0] * 100, "phi": [0.5] * 100, "bak": [0.55] * 100}
    misleads = {"se": [0.5] * 50 + [0.01] * 50, "phi": [0.8] * 100, "bak": [0.6] * 50 + [0.05] * 50}
    _write_curves(folder / "branin_fid50.csv", helps)
    _write_curves(folder / "branin_fid0.csv", misleads)
    want = {"keeps the gain": True, "avoids the loss": True, "phi helps": True, "phi misleads": True}
    assert readme.branin_verdict(tmp_path) == want
    _write_curves(folder / "branin_fid50.csv", {**helps, "bak": [0.95] * 100})  # level with SE: no gain kept
    _write_curves(folder / "branin_fid0.csv", {**misleads, "bak": [0.6] * 100})  # behind SE at trial 100
    assert readme.branin_verdict(tmp_path) == {**want, "keeps the gain": False, "avoids the loss": False}


def test_a_study_with_a_primary_test_is_judged_by_it_alone(root):
    """The quick study's summary has a pre-registered primary test: the table marks its row and the
    verdict line quotes that test's p and verdict (unadjusted), not the unit-level intervals."""
    s = json.loads((root / "reports/emulate/summary.json").read_text())
    lines = readme.study_pair_level(s)
    bak = next(x for x in lines if x.startswith("| BO-BAK |"))
    assert "(primary)" in bak
    verdict = lines[-1]
    assert verdict.startswith("**Primary (pre-registered)**") and s["primary"]["verdict"] in verdict
    assert f"p = {s['primary']['p']:.3g}" in verdict
    assert "Goal met" not in "\n".join(lines)
