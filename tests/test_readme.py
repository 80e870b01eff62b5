"""README's figures are the committed reports': every generated block equals what the reports give."""
import json
import shutil
import subprocess
import sys

from bakgrasp import readme


def test_readme_matches_the_committed_reports(root):
    text = (root / "README.md").read_text(encoding="utf-8")
    assert len(readme.BLOCK.findall(text)) >= 7
    assert readme.render(text, root) == text, "README.md drifted from reports/: run `make readme`"


def test_a_changed_report_number_fails_the_check(root, tmp_path, clean_env):
    shutil.copy(root / "README.md", tmp_path / "README.md")
    shutil.copytree(root / "reports", tmp_path / "reports")
    ev = tmp_path / "reports" / "synthetic_eval.json"
    data = json.loads(ev.read_text())
    data["task"]["overall"]["MAP"] = 0.123
    ev.write_text(json.dumps(data))
    r = subprocess.run([sys.executable, "-m", "bakgrasp.readme", "--check", "--root", str(tmp_path)],
                       capture_output=True, text=True, env=clean_env)
    assert r.returncode == 1 and "**0.123" in r.stdout and "make readme" in r.stderr
    assert subprocess.run([sys.executable, "-m", "bakgrasp.readme", "--root", str(tmp_path)], env=clean_env,
                          capture_output=True).returncode == 0
    assert "**0.123" in (tmp_path / "README.md").read_text()


def test_the_emulation_study_table_agrees_with_the_stage_report(root):
    """The study's per-method success (summary.json) is the stage's success rate over the same unit-runs."""
    study = root / "reports" / "paper" / "emulate_study"
    summary = json.loads((study / "summary.json").read_text())
    rep = json.loads((study / "emulate.json").read_text())
    assert summary["units"] == rep["pairs"] and set(summary["draws"]).isdisjoint(summary["dev_seeds"])
    for m, rate in rep["success_rate"].items():
        assert abs(summary["methods"][m]["success"] - rate) < 1e-4, m
