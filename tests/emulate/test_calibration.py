"""Calibration against the paper's Table 3: the split's discipline, the loss, the check's statistics."""

import numpy as np
import pytest

from bakgrasp import catalog, paper
from bakgrasp.config import compose, defaults, settings
from bakgrasp.emulate import calibration as cal


def test_table3_is_the_papers():
    """15 pairs of the EOD table, ten executions each scored 1-4: 56 % score 4, every pair a 4."""
    assert len(paper.TABLE3) == 15 and set(paper.TABLE3) == set(catalog.ALL_PAIRS) - {"spatula/handover"}
    s = np.array(list(paper.TABLE3.values()))
    assert s.shape == (15, 10) and set(np.unique(s)) <= {1, 2, 3, 4}
    assert (s == 4).mean() == pytest.approx(0.56) and (s == 4).any(axis=1).all()


def test_the_declared_split_covers_the_table_and_is_disjoint():
    c = defaults().emulate.calibration
    assert len(c.fit_pairs) == 8 and len(c.check_pairs) == 7
    assert set(c.fit_pairs).isdisjoint(c.check_pairs) and set(c.fit_pairs) | set(c.check_pairs) == set(paper.TABLE3)
    with pytest.raises(ValueError, match="share"):
        settings(
            compose(
                [
                    "emulate.calibration.check_pairs=[pen/handover,spatula/support,white_pan/handover,"
                    "black_pan/handover,black_pan/support,red_hammer/handover,red_hammer/pound,"
                    "black_hammer/pound]"
                ]
            )
        )
    with pytest.raises(ValueError, match="cover"):
        settings(compose(["emulate.calibration.check_pairs=[knife/cut]"]))


def test_the_declared_split_is_the_mass_stratified_rule():
    """The second declaration's split is :func:`mass_split`'s, as its comment says: by object (no object on
    both sides) and with heavy objects on both sides."""
    c = defaults().emulate.calibration
    fit, check = cal.mass_split(2019, 0.25, 3, 2)
    assert list(c.fit_pairs) == fit and list(c.check_pairs) == check
    objects = [{p.split("/")[0] for p in side} for side in (fit, check)]
    assert objects[0].isdisjoint(objects[1])
    heavy = [{o for o in side if sum(catalog.EOD[o].mass) / 2 >= 0.25} for side in objects]
    assert len(heavy[0]) == 3 and len(heavy[1]) == 2 and len(objects[0]) == 5
    assert cal.mass_split(2019, 0.25, 3, 2) == (fit, check)  # seeded: the same split every time
    assert cal.mass_split(7, 0.25, 3, 2) != (fit, check)


def test_adoption_takes_the_point_nearer_the_robot():
    paper_row = {"shares": [0.2, 0.1, 0.1, 0.6]}
    near = {"shares": [0.25, 0.1, 0.1, 0.55], "paper": paper_row}
    far = {"shares": [0.5, 0.3, 0.0, 0.2], "paper": paper_row}
    assert cal.adopt(near, far)["adopted"] and not cal.adopt(far, near)["adopted"]
    tie = cal.adopt(near, near)
    assert not tie["adopted"] and tie["tv_chosen"] == tie["tv_defaults"] == 0.05  # a tie keeps the defaults


def test_the_table_opens_only_for_its_pairs():
    t = cal.PaperTable(["mug/pour", "knife/cut"])
    assert t.scores("mug/pour") == paper.TABLE3["mug/pour"]
    with pytest.raises(PermissionError, match="pen/handover"):
        t.scores("pen/handover")
    with pytest.raises(ValueError, match="spatula/handover"):
        cal.PaperTable(["spatula/handover"])  # never run on the robot


def constructed(seen: list):
    """A cell with a known best point: at slip 0.5 it scores exactly the paper's rows of the pairs it is
    given (loss 0), elsewhere every execution 1; two draws."""

    def evaluate(point, pairs):
        seen.append(tuple(pairs))
        rows = {p: paper.TABLE3[p] if point["cell.standoff_slip"] == 0.5 else (1,) * 10 for p in pairs}
        return {f"{d}/{p}": (p, [float(s) for s in rows[p]]) for d in (100, 101) for p in pairs}

    return evaluate


def test_the_fit_reads_only_the_fit_pairs_and_takes_the_least_loss():
    c = defaults().emulate.calibration
    dials = [cal.Dial("cell.standoff_slip", (0.3, 0.5, 0.6)), cal.Dial("cell.pad_patch_radius", (0.003, 0.005))]
    seen: list = []
    table = cal.PaperTable(c.fit_pairs)
    out = cal.fit(dials, constructed(seen), table)
    assert {p for call in seen for p in call} == set(c.fit_pairs)  # the cell ran on the fit pairs only
    assert table.read == set(c.fit_pairs)  # and the paper's rows read are theirs only
    target = cal.classes([s for p in c.fit_pairs for s in paper.TABLE3[p]])
    assert out["target"] == pytest.approx(target, abs=1e-4)
    # slip 0.5 matches (loss 0); the two patch levels tie there and the tie goes to the middle level's side
    assert out["chosen"] == {"cell.standoff_slip": 0.5, "cell.pad_patch_radius": 0.003} and out["loss"] == 0.0
    worst = next(r for r in out["grid"] if r["point"]["cell.standoff_slip"] == 0.3)
    assert worst["loss"] == pytest.approx(cal.tv(cal.classes([1.0]), target), abs=1e-6)  # 1 - P(below 2) = 0.9


def test_a_unit_of_a_foreign_pair_stops_the_fit():
    c = defaults().emulate.calibration

    stray = c.check_pairs[0]

    def leaky(point, pairs):
        return {f"100/{stray}": (stray, [4.0] * 10)}

    with pytest.raises(PermissionError, match=stray):
        cal.fit([cal.Dial("cell.standoff_slip", (0.5,))], leaky, cal.PaperTable(c.fit_pairs))


def test_the_check_clusters_by_pair():
    """Two pairs, one always succeeding and one never: P(4) is 0.5, and the pair-level interval spans the
    two pairs' extremes (a unit-level one, over 20 units, would be narrow)."""
    units = {f"{d}/mug/pour": ("mug/pour", [4.0] * 10) for d in range(10)}
    units |= {f"{d}/knife/cut": ("knife/cut", [1.0] * 10) for d in range(10)}
    table = cal.PaperTable(["mug/pour", "knife/cut"])
    out = cal.check(units, table, resamples=2000)
    assert out["p_score4"] == 0.5 and out["success_within_10"] == 0.5
    assert out["p_score4_ci"][0] == 0.0 and out["p_score4_ci"][1] == 1.0
    assert out["paper"]["p_score4"] == pytest.approx(np.mean([0.7, 0.4]))


def test_a_tiny_calibration_fits_checks_and_judges_adoption(tmp_path):
    """The whole pipeline on a one-point grid (the defaults), one dev draw, a 3-grasp top-k: every fit
    pair's unit and every check pair's is written once (the defaults' check reuses the chosen point's
    units: the same point), and the report holds the goals, the adoption (a tie keeps the defaults) and
    provenance."""
    import csv
    import json

    import torch

    from bakgrasp.model import TOGCNN, save_model
    from bakgrasp.pipeline.emulate_calibration import point_name, run_calibration

    from .test_stage import TINY, TINY_META

    data, reports = tmp_path / "data", tmp_path / "reports"
    torch.manual_seed(0)
    save_model(data / "model" / "model.pt", TOGCNN(defaults().model), TINY_META)
    over = [
        *TINY,
        "emulate.calibration.draws=1",
        "emulate.cell.decomposition=vhacd",  # ~1 s per object; CoACD takes up to 22 s
        "emulate.cell.vhacd_resolution=10000",
        "emulate.calibration.dials=[{key: cell.standoff_slip, levels: [0.5]}]",
        f"paths.data={data}",
        f"paths.reports={reports}",
    ]
    out = run_calibration(compose(over))
    point = {"cell.standoff_slip": 0.5}
    units = sorted((data / "emulate_calibration" / point_name(point) / "pairs" / "100").glob("*.json"))
    assert len(units) == 15  # 8 fit + 7 check pairs, one draw
    rep = json.loads((reports / "emulate_fidelity" / "calibration.json").read_text())
    assert rep["fit"]["chosen"] == point and rep["defaults"]["point"] == point
    assert rep["check"]["pairs"] == sorted(defaults().emulate.calibration.check_pairs)
    assert not rep["adoption"]["adopted"]  # the chosen point is the defaults: a tie keeps them
    assert rep["provenance"]["commit"] and rep["provenance"]["seeds"] == {"draws": [100]}
    rows = list(csv.DictReader((reports / "emulate_fidelity" / "calibration_units.csv").open()))
    assert [r["split"] for r in rows].count("fit") == 8 and [r["split"] for r in rows].count("check") == 7
    assert out["goals"]["rule"].startswith("check.p_score4")
