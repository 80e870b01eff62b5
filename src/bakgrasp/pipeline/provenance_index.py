"""Where a committed report without its own ``provenance`` came from: ``reports/provenance_index.json``.

Every stage, study and benchmark now writes ``provenance`` into its report (:func:`.stage.provenance`).
Reports committed before that (the quick profile's until ``make repro`` runs again, the paper profile's
learning runs, the benchmarks until ``make bench``, the earlier studies kept for comparison) cannot be
stamped after the fact without claiming what is not known — the resolved config and the command of a
run made by older code.  This index records what *is* known, from git: per such report, its bytes'
SHA-256 and the commit that last changed it (the run's output was committed there; the code that made it
is that commit or an earlier one).  A report rewritten by a run carries its own provenance and leaves the
index; a report changed without it no longer matches its entry, and ``--check`` (and the test suite)
fails::

    python -m bakgrasp.pipeline.provenance_index           # rewrite the index from git
    python -m bakgrasp.pipeline.provenance_index --check   # exit 1 naming each report with neither

The DVC metric views (``reports/metrics/``: flat numbers for ``dvc metrics diff``, each from the stage
report beside it) and dvclive's live files (``reports/train_live/``) are views, not reports, and are
left out.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path
from typing import Any

from ..config import repo_root
from ..errors import BadData
from ..io import file_sha, read_json, write_json

INDEX = "reports/provenance_index.json"
VIEWS = ("reports/metrics/", "reports/train_live/")


def reports(root: Path) -> list[str]:
    """The JSON reports under ``reports/`` (repository-relative, sorted), less the views and the index."""
    found = (p.relative_to(root).as_posix() for p in (root / "reports").rglob("*.json"))
    return sorted(r for r in found if r != INDEX and not r.startswith(VIEWS))


def unstamped(root: Path) -> list[str]:
    """The reports that carry no ``provenance`` of their own (an unreadable one counts as unstamped)."""
    out = []
    for rel in reports(root):
        try:
            stamped = isinstance(doc := read_json(root / rel), dict) and "provenance" in doc
        except BadData:
            stamped = False
        if not stamped:
            out.append(rel)
    return out


def last_commit(root: Path, rel: str) -> dict[str, str] | None:
    """The commit that last changed ``rel`` (hash, date, subject), or None where git has no record of it."""
    cmd = ["git", "-C", str(root), "log", "-1", "--format=%H%x00%cs%x00%s", "--", rel]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60).stdout.strip()
    if not out:
        return None
    commit, date, subject = out.split("\x00", 2)
    return {"commit": commit, "date": date, "subject": subject}


def build(root: Path) -> dict[str, Any]:
    """The index of :func:`unstamped` reports: each one's SHA-256 and the commit that last changed it."""
    entries = {}
    for rel in unstamped(root):
        entries[rel] = {"sha256": file_sha(root / rel, digits=64), "committed_in": last_commit(root, rel)}
    return {"about": __doc__.strip().splitlines()[0], "reports": entries}


def check(root: Path) -> list[str]:
    """One line per report that carries no provenance and does not match an index entry."""
    index = read_json(root / INDEX)["reports"] if (root / INDEX).is_file() else {}
    bad = []
    for rel in unstamped(root):
        entry = index.get(rel)
        if entry is None:
            bad.append(f"{rel}: no provenance and not in {INDEX}")
        elif entry.get("sha256") != file_sha(root / rel, digits=64):
            bad.append(f"{rel}: changed since {INDEX} recorded it, and carries no provenance")
        elif not entry.get("committed_in"):
            bad.append(f"{rel}: {INDEX} has no commit for it (commit the report, then rebuild the index)")
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m bakgrasp.pipeline.provenance_index", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--check", action="store_true", help="fail naming each report with neither provenance nor entry")
    args = ap.parse_args(argv)
    root = repo_root()
    if args.check:
        bad = check(root)
        for line in bad:
            print(line, file=sys.stderr)
        return 1 if bad else 0
    index = build(root)
    write_json(root / INDEX, index)
    print(f"{INDEX}: {len(index['reports'])} reports without their own provenance, of {len(reports(root))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
