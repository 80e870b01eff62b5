"""The reports of a BO suite's first N runs from its raw curves (``bakgrasp.pipeline.bo_bench.first_runs``).

    python scripts/bo_first_runs.py DATA_BO_DIR OUT_DIR RUNS [METHOD ...]

e.g. the like-sized shortcut-engine baseline of the engine-fidelity rerun (docs/results.md):
    python scripts/bo_first_runs.py outputs/fast/data/bo reports/paper/bo_fidelity/adam 10 random se phi sum bak
"""

from __future__ import annotations

import sys
from pathlib import Path

from bakgrasp.pipeline.bo_bench import first_runs


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    data, out, runs, *methods = argv
    s = first_runs(Path(data), Path(out), int(runs), methods or None)
    print(f"{out}: {', '.join(k for k in s if k != 'source')} ({runs} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
