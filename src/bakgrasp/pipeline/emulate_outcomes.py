"""The emulation study's secondary outcomes from its committed per-unit results (#31, item 4).

Time to first success (survival curves) and the best score within the trials, per method, pair-level
against top-10 (:mod:`bakgrasp.emulate.outcomes`) — read from ``units.csv`` only, so anyone with the
committed file reproduces them::

    python -m bakgrasp.pipeline.emulate_outcomes reports/emulate/units.csv [--trials 10]
    # → outcomes.json and survival.png beside units.csv
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import sys
from pathlib import Path

from ..config import defaults
from ..emulate.outcomes import outcomes, plot_survival, read_units
from ..errors import InputError
from ..io import write_json
from .stage import provenance

log = logging.getLogger(__name__)


def run_outcomes(units_csv: Path, trials: int) -> dict:
    data = read_units(units_csv, trials)
    digest = hashlib.sha256(units_csv.read_bytes()).hexdigest()
    out = {
        "source": units_csv.name,
        **outcomes(data, trials),
        # made from the file alone: no config section, the file's digest and its units
        "provenance": provenance(defaults(), (), {"source_sha256": digest, "units": len(data["units"])}, "float64"),
    }
    write_json(units_csv.with_name("outcomes.json"), out)
    plot_survival(
        out,
        units_csv.with_name("survival.png"),
        f"time to first success: {out['units']} units, {out['pairs']} pairs",
    )
    return out


def main(argv: list[str] | None = None) -> int:
    prog = "python -m bakgrasp.pipeline.emulate_outcomes"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("units", type=Path, help="a study's units.csv")
    ap.add_argument("--trials", type=int, default=10)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        out = run_outcomes(a.units, a.trials)
    except InputError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    log.info(
        "outcomes: mean trials to a Success %s",
        ", ".join(f"{m} {v['mean']:.2f}" for m, v in out["trials_to_success"].items()),
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
