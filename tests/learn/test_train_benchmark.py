"""``benchmarks/train_throughput.py`` times the trainer against a plain reference of the *same* network: the
reference must compute the same function (else the speed-up compares two models), and the benchmark runs."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import torch

from bakgrasp.config import defaults

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks" / "train_throughput.py"


def _bench_module():
    spec = importlib.util.spec_from_file_location("train_throughput", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_reference_network_computes_the_current_one():
    mod = _bench_module()
    cfg = defaults(["profile=paper"]).model  # the benchmark's network, its gripper crop included
    torch.manual_seed(0)
    net = mod.TOGCNN(cfg).eval()
    ref = mod.ReferenceTOGCNN(cfg).eval()
    ref.load_state_dict(net.state_dict())
    vox = (torch.rand(2, 1, 50, 50, 50) > 0.7).float()
    g = torch.rand(2, 40, 8) * 2 - 1
    with torch.no_grad():
        for a, b in zip(net(vox, g), ref(vox, g)):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)


def test_the_benchmark_runs_and_ends_with_its_json():
    run = subprocess.run(
        [sys.executable, str(BENCH), "--train", "2", "--val", "1", "--grasps", "16", "--repeats", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["objects"] == 2 and out["epoch_s"] > 0 and out["reference_epoch_s"] > 0
