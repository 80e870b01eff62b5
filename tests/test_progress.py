"""Progress in a log file: plain periodic lines, no escape codes or carriage returns."""

import io
import os
import subprocess
import sys

from bakgrasp.progress import PlainProgress


def test_plain_progress_writes_whole_lines_with_counts_and_postfix():
    out = io.StringIO()
    bar = PlainProgress(range(5), desc="train", unit="epoch", initial=1, total=6, interval=0.0, stream=out)
    for _ in bar:
        bar.set_postfix(val=0.123456)
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0].startswith("train: 2/6 epoch (33 %)") and lines[-1].startswith("train: 6/6 epoch (100 %)")
    assert lines[-1].endswith("val=0.1235")


def test_a_stage_logging_to_a_file_writes_no_bar(tmp_path, root):
    """run_map under a non-terminal stderr: the summary line and the progress lines are separate lines."""
    code = (
        "from bakgrasp.parallel import LocalExecutor, run_map; "
        "print(sum(run_map(LocalExecutor(workers=1), abs, [-1, -2, -3], desc='units')))"
    )
    env = {k: v for k, v in os.environ.items() if k != "TQDM_DISABLE"}
    with open(tmp_path / "log", "w") as log:
        r = subprocess.run(
            [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=log, text=True, env=env, cwd=root, timeout=120
        )
    err = (tmp_path / "log").read_text()
    assert r.stdout.strip() == "6" and "\r" not in err and err.strip().splitlines()[-1].startswith("units: 3/3 obj")
