"""Run every benchmark in benchmarks/ (or those named), show its output, and keep its last line of JSON,
with the machine, date and provenance (commit, command), in reports/benchmarks/<name>.json — the
committed report README's timing table is generated from (`make bench`)."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from bakgrasp.config import defaults  # noqa: E402
from bakgrasp.io import write_json  # noqa: E402
from bakgrasp.model import machine_info  # noqa: E402
from bakgrasp.pipeline.stage import provenance  # noqa: E402


def main(names: list[str]) -> int:
    files = sorted((ROOT / "benchmarks").glob("*.py"))
    if names:
        files = [f for f in files if f.stem in names]
    failed = 0
    for f in files:
        print(f"== {f.relative_to(ROOT)}", flush=True)
        proc = subprocess.run([sys.executable, str(f)], cwd=ROOT, capture_output=True, text=True)
        sys.stdout.write(proc.stdout)
        if proc.returncode != 0:
            sys.stderr.write(proc.stderr[-3000:])
            failed += 1
            continue
        result = json.loads(proc.stdout.strip().splitlines()[-1])
        cpu = machine_info("cpu", "auto")  # the CPU model and whether it has bf16 instructions (scoring speed)
        result["machine"] = {
            "cpus": len(os.sched_getaffinity(0)),
            "processor": platform.processor() or platform.machine(),
            "cpu": cpu["cpu"],
            "bf16_instructions": cpu["bf16_instructions"],
            "python": platform.python_version(),
            "date": datetime.date.today().isoformat(),
        }
        prov = provenance(defaults(), (), None, cpu["precision"])  # a benchmark's settings are its own code
        result["provenance"] = {**prov, "command": f"{Path(sys.executable).name} {f.relative_to(ROOT)}"}
        write_json(ROOT / "reports" / "benchmarks" / f"{f.stem}.json", result)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
