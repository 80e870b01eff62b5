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


def test_pooled_emulate_rates_come_from_the_per_pair_tables(root):
    pairs = readme.pair_successes(root / "reports" / "paper" / "emulate" / "topk.md")
    rep = json.loads((root / "reports" / "paper" / "emulate" / "emulate.json").read_text())
    assert len(pairs) == rep["pairs"]
    for m, rate in rep["success_rate"].items():
        assert abs(sum(p[m] for p in pairs.values()) / len(pairs) - rate) < 1e-9, m
