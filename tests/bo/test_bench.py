"""The bo_bench stage on tiny configs: summary, plots, CSVs, MLflow step metrics, Hydra sweeps."""

import json
import subprocess
import sys
from pathlib import Path

import mlflow
import numpy as np
import pytest

from bakgrasp.bo.curves import mean_ci, y_scale
from bakgrasp.pipeline.bo_bench import run_bo_bench

TINY = [
    "bo.runs=2",
    "bo.trials=5",
    "bo.fit.steps_first=10",
    "bo.fit.steps=3",
    "bo.acq_opt.raw_samples=32",
    "bo.acq_opt.steps=3",
    "bo.phi_study.runs=2",
]


def test_mean_ci_is_student_t():
    x = np.array([[1.0, 2.0], [3.0, 2.0], [5.0, 2.0]])
    m, h = mean_ci(x)
    np.testing.assert_allclose(m, [3.0, 2.0])
    np.testing.assert_allclose(h, [4.302652729911275 * 2.0 / np.sqrt(3), 0.0])


def test_stage_writes_summary_plots_csv_and_logs_curves(compose, tmp_path):
    cfg = compose(
        "bench=ackley2d",
        "tracking.enabled=true",
        "bo.phi_study.benchmarks=[ackley2d]",
        "bo.phi_study.variants=[exact,misleading]",
        *TINY,
    )
    summary = run_bo_bench(cfg)
    on_disk = json.loads((tmp_path / "reports" / "bo" / "summary.json").read_text())
    assert on_disk["ackley2d"].keys() == {"random", "se", "phi", "sum", "bak", "pibo", "bak_pibo"}
    row = on_disk["ackley2d"]["bak"]
    assert {"final_mean", "ci95", "runs", "trials"} <= row.keys() and row["runs"] == 2 and row["trials"] == 5
    assert 0.0 <= row["se_share"] <= 1.0
    assert "seconds" in on_disk and "fallbacks" in on_disk
    assert on_disk["engine"] == cfg.bo.engine == "fast"  # the tests' (quick) profile
    prov = on_disk["provenance"]
    assert len(prov["commit"]) == 40 and len(prov["config_hash"]) == 16 and prov["seeds"] == {"bo.seed": cfg.bo.seed}
    assert prov["config_sections"] == ["bench", "bo"] and prov["precision"] == "float64"
    assert set(on_disk["phi_study"]["ackley2d"]) == {"exact", "misleading"}
    # se does not see phi: its curve is shared between variants
    st = on_disk["phi_study"]["ackley2d"]
    assert st["exact"]["se"] == st["misleading"]["se"]
    assert st["exact"]["phi"] == summary["ackley2d"]["phi"]
    for f in ("ackley2d.png", "ackley2d.csv", "phi_study.png", "phi_study.csv"):
        assert (tmp_path / "reports" / "bo" / f).stat().st_size > 200, f
    header = (tmp_path / "reports" / "bo" / "ackley2d.csv").read_text().splitlines()[0]
    assert header == "method,trial,mean,lo,hi"
    curves = np.load(tmp_path / "data" / "bo" / "ackley2d.npz")
    assert curves["bak"].shape == (2, 5) and (np.diff(curves["bak"], axis=1) <= 1e-12).all()  # best so far
    assert curves["bak_kernel"].shape == (2, 5) and (curves["bak_kernel"][:, 0] == -1).all()
    assert set(np.unique(curves["bak_kernel"][:, 1:])) <= {0, 1}
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("bakgrasp/bo_bench")
    runs = client.search_runs([exp.experiment_id])
    names = {r.info.run_name for r in runs}
    assert {"bo_bench", "ackley2d/bak/exact", "ackley2d/bak/misleading"} <= names
    child = next(r for r in runs if r.info.run_name == "ackley2d/bak/exact")
    hist = client.get_metric_history(child.info.run_id, "best_so_far_mean")
    assert [m.step for m in hist] == [1, 2, 3, 4, 5]
    parent = next(r for r in runs if r.info.run_name == "bo_bench")
    assert child.data.tags["mlflow.parentRunId"] == parent.info.run_id


def test_the_phi_study_runs_only_what_the_main_runs_lack(compose):
    """The stage's units: the main benchmarks, then per study benchmark its exact-φ methods only when the main
    runs do not hold them at the study's size, and each degraded variant's informed methods."""
    from bakgrasp.pipeline.bo_bench import plan

    base = ["bench=ackley2d", "bo.phi_study.benchmarks=[ackley2d]", "bo.phi_study.variants=[exact,noisy]", *TINY]
    got = [(u.name, u.variant, u.methods, u.runs) for u in plan(compose(*base))]
    informed = ("phi", "sum", "bak", "pibo", "bak_pibo")
    assert got == [
        ("ackley2d", "exact", ("random", "se", "phi", "sum", "bak", "pibo", "bak_pibo"), 2),
        ("ackley2d", "noisy", informed, 2),
    ]
    more = [(u.name, u.variant, u.methods) for u in plan(compose(*base, "bo.phi_study.runs=3"))]
    assert more[1] == ("ackley2d", "exact", ("se", *informed)) and more[2][1] == "noisy"
    other = plan(compose(*base, "bo.phi_study.benchmarks=[ackley10d]"))
    assert [(u.name, u.variant) for u in other] == [
        ("ackley2d", "exact"),
        ("ackley10d", "exact"),
        ("ackley10d", "noisy"),
    ]


def test_same_seed_same_summary(compose, tmp_path):
    cfg = compose("bench=ackley2d", "bo.phi_study.enabled=false", "bo.methods=[random,bak]", *TINY)
    a = run_bo_bench(cfg)["ackley2d"]
    b = run_bo_bench(cfg)["ackley2d"]
    assert a == b


def test_bad_names_are_clear(compose):
    with pytest.raises(ValueError, match="bo.method"):
        run_bo_bench(compose("bench=ackley2d", "bo.method=tpe", *TINY))
    with pytest.raises(ValueError, match="bench.names"):
        run_bo_bench(compose("bench.names=[sphere]", *TINY))


@pytest.mark.slow
def test_hydra_multirun_sweep(root, tmp_path, tiny_overrides, clean_env):
    over = [o for o in tiny_overrides if not o.startswith(("tracking.enabled", "paths."))]
    cmd = [
        sys.executable,
        "stages/bo_bench.py",
        "-m",
        "bench=ackley2d,rastrigin10d",
        "bo.method=se,bak",
        "bo.phi_study.enabled=false",
        f"hydra.sweep.dir={tmp_path}/sweep",
        *TINY,
        *over,
    ]
    r = subprocess.run(cmd, cwd=root, env=clean_env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    for job in range(4):
        s = json.loads((tmp_path / "sweep" / str(job) / "reports" / "bo" / "summary.json").read_text())
        assert len([k for k in s if k not in ("seconds", "fallbacks", "engine", "provenance")]) == 1
    client = mlflow.MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("bakgrasp/bo_bench")
    runs = client.search_runs([exp.experiment_id])
    sweep = [x for x in runs if x.data.tags.get("bakgrasp.sweep") == "true"]
    stage_runs = [x for x in runs if x.info.run_name.startswith("bo_bench: ")]  # named by the swept overrides
    assert len(sweep) == 1 and len(stage_runs) == 4
    assert {x.info.run_name for x in stage_runs} == {
        f"bo_bench: bench={b} bo.method={m}" for b in ("ackley2d", "rastrigin10d") for m in ("se", "bak")
    }
    assert {x.data.tags["mlflow.parentRunId"] for x in stage_runs} == {sweep[0].info.run_id}


def test_the_first_runs_of_a_suite_are_the_runs_a_smaller_suite_makes(compose, tmp_path):
    """``first_runs`` of a 3-run suite's raw curves equals the reports of a 2-run suite with the same seed:
    members are seeded by run index, and the batched engine treats them separately."""
    import json

    from bakgrasp.pipeline.bo_bench import first_runs, run_bo_bench

    base = [*TINY, "bench.names=[ackley2d]", "bo.phi_study.enabled=false", "bo.methods=[random,se,bak]"]
    big = compose(*base, "bo.runs=3", f"paths.data={tmp_path / 'big'}", f"paths.reports={tmp_path / 'big'}")
    small = compose(*base, "bo.runs=2", f"paths.data={tmp_path / 'small'}", f"paths.reports={tmp_path / 'small'}")
    run_bo_bench(big)
    want = run_bo_bench(small)["ackley2d"]
    got = first_runs(tmp_path / "big" / "bo", tmp_path / "sub", 2)["ackley2d"]
    for m in ("random", "se", "bak"):
        assert abs(got[m]["final_mean"] - want[m]["final_mean"]) < 1e-6 * max(1.0, abs(want[m]["final_mean"])), m
    assert json.loads((tmp_path / "sub" / "summary.json").read_text())["ackley2d"]["se"]["runs"] == 2
    assert (tmp_path / "sub" / "ackley2d.csv").is_file() and (tmp_path / "sub" / "ackley2d.png").is_file()
    # the figures drawn again from the committed CSVs (scripts/redraw.py): the statistics the CSV keeps are the runs'
    from bakgrasp.bo.curves import curve_stats, read_stats

    with np.load(tmp_path / "big" / "bo" / "ackley2d.npz") as z:
        want_stats = curve_stats({m: z[m][:2] for m in ("random", "se", "bak")})
    for m, (mean, lo, hi) in read_stats(tmp_path / "sub" / "ackley2d.csv")[("", "")].items():
        for a, b in zip((mean, lo, hi), want_stats[m]):
            assert np.allclose(a, b, atol=1e-6), m
    (tmp_path / "sub" / "ackley2d.png").unlink()
    out = subprocess.run(
        [sys.executable, "scripts/redraw.py", "bo", str(tmp_path / "sub"), "fast"],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.split() == [str(tmp_path / "sub" / "ackley2d.png")]
    assert (tmp_path / "sub" / "ackley2d.png").stat().st_size > 5000


def test_curves_that_all_end_near_zero_get_a_symlog_axis():
    """Branin's methods fall from ~70 to 1e-3-0.8: on a linear axis all lie flat on 0; Ackley's end at
    0-4 of 14, readable linearly."""

    def stats(start, finals):
        return {f"m{i}": (np.geomspace(start, max(f, 1e-9), 50), None, None) for i, f in enumerate(finals)}

    scale, kw = y_scale(stats(73.0, [0.5, 0.0011, 0.0006, 0.79]))
    assert scale == "symlog" and kw["linthresh"] == pytest.approx(1e-4)
    assert y_scale(stats(14.3, [4.08, 1.0, 0.0]))[0] == "linear"
