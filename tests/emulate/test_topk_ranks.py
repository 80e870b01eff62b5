"""``scripts/topk_ranks.py`` (#31's rank table) on constructed unit files with known answers, ragged runs too."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _unit(folder: Path, draw: int, obj: str, runs: list[list[float]]) -> None:
    (folder / str(draw)).mkdir(parents=True, exist_ok=True)
    unit = {"draw": draw, "object": obj, "task": "t", "topk": runs, "params_hash": "h"}
    (folder / str(draw) / f"{obj}__t.json").write_text(json.dumps(unit))


def test_rank_shares_count_only_runs_that_reach_the_rank(tmp_path):
    """Every full unit: one run all 4s, one with a 4 at rank 1 only → rank 1 = 1, ranks 2–10 = 0.5. One ragged
    unit (runs of 9: one all 4s, one all 0s) counts at ranks 1–9 and is left out at rank 10."""
    pairs = tmp_path / "pairs"
    for draw in (0, 1):
        for obj in "abcd":
            _unit(pairs, draw, obj, [[4.0] * 10, [4.0] + [1.0] * 9])
    _unit(pairs, 2, "a", [[4.0] * 9, [0.0] * 9])
    out = tmp_path / "ranks.json"
    run = subprocess.run(
        [sys.executable, "scripts/topk_ranks.py", str(pairs), str(out)], cwd=ROOT, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    res = json.loads(out.read_text())
    assert res["units"] == 9 and res["pairs"] == 4
    r1, r5, r10 = res["per_rank"][0], res["per_rank"][4], res["per_rank"][9]
    assert r1["units"] == 9 and abs(r1["p_score4"] - round(8.5 / 9, 4)) < 1e-9
    assert r5["units"] == 9 and abs(r5["p_score4"] - 0.5) < 1e-9  # the ragged unit's rank 5 is 0.5 too
    assert r10["units"] == 8 and r10["p_score4"] == 0.5 and r10["ci95"] == [0.5, 0.5]
    assert res["rank1_minus_rank10"] == {"diff": 0.5, "ci95": [0.5, 0.5]} and res["goal_holds"]
