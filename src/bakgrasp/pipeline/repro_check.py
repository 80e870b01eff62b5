"""Does a reproduction hold?  ``python -m bakgrasp.pipeline.repro_check`` (the last step of ``make repro``).

Every number a committed report gives with a 95 % interval (a ``ci95`` beside it: ``[lo, hi]``, or a
half-width) is looked up in the same report of the working tree — the user's run — and judged: inside the
committed interval or not.  The committed reports are read from git (``HEAD``), the user's from
``reports/``.  Quick-profile numbers move across machines (float reductions; bf16 autocast only on CPUs
with bf16 instructions): each report's ``machine`` says what made it.  The check informs; it never fails
the reproduction (exit 0), except on an unreadable report (exit 2).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any, Iterator

REPORTS = ("reports/synthetic_eval.json", "reports/bo/summary.json")


def intervals(node: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], float, float, float]]:
    """(path of a number, its value, lo, hi) of every number with a ``ci95`` sibling in a report."""
    if not isinstance(node, dict):
        return
    ci = node.get("ci95")
    if isinstance(ci, dict):
        for key, bounds in ci.items():
            v = node.get(key)
            if isinstance(v, (int, float)) and isinstance(bounds, list) and len(bounds) == 2 and None not in bounds:
                yield (*path, key), float(v), float(bounds[0]), float(bounds[1])
    elif isinstance(ci, (int, float)) and isinstance(node.get("final_mean"), (int, float)):
        v = float(node["final_mean"])  # bo summaries: mean ± half-width
        yield (*path, "final_mean"), v, v - float(ci), v + float(ci)
    for key, child in node.items():
        if key != "ci95":
            yield from intervals(child, (*path, key))


def lookup(node: Any, path: tuple[str, ...]) -> float | None:
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return float(node) if isinstance(node, (int, float)) else None


def committed(root: Path, rel: str, rev: str = "HEAD") -> Any | None:
    r = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{rel}"], capture_output=True, text=True)
    return json.loads(r.stdout) if r.returncode == 0 else None


def compare(ref: Any, mine: Any) -> list[dict[str, Any]]:
    """One row per committed interval: the committed value and interval, the user's value, inside or not."""
    rows = []
    for path, v, lo, hi in intervals(ref):
        got = lookup(mine, path)
        rows.append(
            {
                "metric": ".".join(path),
                "committed": v,
                "lo": lo,
                "hi": hi,
                "yours": got,
                "inside": None if got is None else lo <= got <= hi,
            }
        )
    return rows


def machine_line(report: Any) -> str:
    m = report.get("machine") if isinstance(report, dict) else None
    if not m:
        return "not recorded"
    return f"{m.get('precision')} on {m.get('cpu')} (bf16 instructions: {m.get('bf16_instructions')})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bakgrasp.pipeline.repro_check", description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=Path.cwd())
    ap.add_argument("--rev", default="HEAD", help="the commit whose reports are the reference")
    a = ap.parse_args(argv)
    total = inside = 0
    for rel in REPORTS:
        ref = committed(a.root, rel, a.rev)
        path = a.root / rel
        if ref is None or not path.is_file():
            print(f"{rel}: {'not committed' if ref is None else 'not made by this run'}; skipped")
            continue
        try:
            mine = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            print(f"repro_check: error: {path}: unreadable ({exc})", file=sys.stderr)
            return 2
        rows = compare(ref, mine)
        print(f"{rel}: committed by {machine_line(ref)}; yours by {machine_line(mine)}")
        for r in rows:
            verdict = "—" if r["inside"] is None else ("inside" if r["inside"] else "OUTSIDE")
            yours = "missing" if r["yours"] is None else f"{r['yours']:.4g}"
            print(
                f"  {r['metric']:<44} committed {r['committed']:.4g} [{r['lo']:.4g}, {r['hi']:.4g}]  "
                f"yours {yours:<8} {verdict}"
            )
        total += len(rows)
        inside += sum(bool(r["inside"]) for r in rows)
    print(f"repro_check: {inside} of {total} numbers inside the committed 95 % intervals")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
