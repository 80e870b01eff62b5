"""Draw committed figures again from the reports beside them (no rerun): the statistics are in the CSV/JSON.

    python scripts/redraw.py bo FOLDER ENGINE            # a bo report folder (bakgrasp.bo.curves.redraw)
    python scripts/redraw.py emulate FOLDER N_INIT       # FOLDER/emulate.json → FOLDER[/emulate]/bo_curves.png

ENGINE names the engine that made the runs (`bo.engine`: fast | lbfgs_fit | lbfgs | converged), for the titles;
N_INIT is `emulate.experiments.n_init`. The committed paper-profile figures were redrawn with:
    python scripts/redraw.py bo reports/paper/bo_fast fast
    python scripts/redraw.py bo reports/paper/bo_fidelity/adam fast
    python scripts/redraw.py bo reports/paper/bo_fidelity/lbfgs_fit lbfgs_fit
    python scripts/redraw.py bo reports/paper/bo_fidelity/lbfgs_both lbfgs
    python scripts/redraw.py emulate reports/paper/emulate_study 3
    python scripts/redraw.py emulate reports/paper/emulate_study/first 3
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    if len(argv) == 3 and argv[0] == "bo":
        from bakgrasp.bo.curves import engine_label, redraw

        for png in redraw(Path(argv[1]), engine_label(argv[2])):
            print(png)
        return 0
    if len(argv) == 3 and argv[0] == "emulate":
        from bakgrasp.emulate.report import bo_curves_figure

        folder = Path(argv[1])
        summary = json.loads((folder / "emulate.json").read_text(encoding="utf-8"))
        out = folder / "emulate" if (folder / "emulate").is_dir() else folder
        bo_curves_figure(summary, out / "bo_curves.png", int(argv[2]))
        print(out / "bo_curves.png")
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
