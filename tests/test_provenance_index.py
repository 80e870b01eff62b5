"""Every committed report says where it came from: its own ``provenance``, or an entry of
``reports/provenance_index.json`` that matches its bytes (:mod:`bakgrasp.pipeline.provenance_index`)."""

import json
import os
import subprocess
import sys

from bakgrasp.pipeline import provenance_index as pi


def test_every_committed_report_has_provenance_or_a_matching_index_entry(root):
    assert pi.check(root) == []
    index = json.loads((root / pi.INDEX).read_text())["reports"]
    assert all(not rel.startswith(pi.VIEWS) for rel in index)


def _repo(tmp_path):
    (tmp_path / "reports" / "metrics").mkdir(parents=True)
    (tmp_path / "reports" / "old.json").write_text('{"x": 1}')
    (tmp_path / "reports" / "new.json").write_text('{"x": 2, "provenance": {"commit": "abc"}}')
    (tmp_path / "reports" / "metrics" / "view.json").write_text('{"x": 3}')
    for cmd in (["init", "-q"], ["add", "."], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "r"]):
        subprocess.run(["git", "-C", str(tmp_path), *cmd], check=True)
    return tmp_path


def test_the_index_records_the_commit_and_fails_when_a_report_changes_without_provenance(tmp_path):
    repo = _repo(tmp_path)
    assert pi.check(repo) == ["reports/old.json: no provenance and not in reports/provenance_index.json"]
    index = pi.build(repo)
    assert list(index["reports"]) == ["reports/old.json"]  # not the stamped one, not the metric view
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert index["reports"]["reports/old.json"]["committed_in"]["commit"] == head.strip()
    (repo / pi.INDEX).write_text(json.dumps(index))
    assert pi.check(repo) == []
    (repo / "reports" / "old.json").write_text('{"x": 10}')  # rewritten by hand, or by old code
    assert pi.check(repo) == [f"reports/old.json: changed since {pi.INDEX} recorded it, and carries no provenance"]
    (repo / "reports" / "old.json").write_text('{"x": 10, "provenance": {"commit": "def"}}')  # a run's own stamp
    assert pi.check(repo) == []


def test_the_check_command_exits_1_naming_the_report(tmp_path):
    repo = _repo(tmp_path)
    env = {**os.environ, "BAKGRASP_ROOT": str(repo)}
    cmd = [sys.executable, "-m", "bakgrasp.pipeline.provenance_index"]
    out = subprocess.run([*cmd, "--check"], env=env, capture_output=True, text=True)
    assert out.returncode == 1 and "reports/old.json: no provenance" in out.stderr
    assert subprocess.run(cmd, env=env, capture_output=True, text=True).returncode == 0  # rebuild the index
    assert subprocess.run([*cmd, "--check"], env=env, capture_output=True, text=True).returncode == 0
