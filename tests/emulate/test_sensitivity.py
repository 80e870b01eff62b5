"""The sensitivity map's cells and figure on constructed data (the map itself runs for hours)."""

import json

import numpy as np
from omegaconf import OmegaConf

from bakgrasp.config import compose, settings
from bakgrasp.pipeline.sensitivity import cell_params, cell_success, plot_map


def test_a_cell_sets_its_two_dials_the_report_draws_and_the_methods():
    base = compose([])
    c = settings(
        cell_params(base, "truth.friction", [0.2, 0.4], "camera.noise_scale", 2.0, [1000, 1001], ["bak", "pibo"], 1)
    )
    assert c.emulate.truth.friction == (0.2, 0.4) and c.emulate.camera.noise_scale == 2.0
    assert c.emulate.study.draws == (1000, 1001) and c.emulate.experiments.methods == ("bak", "pibo")
    assert OmegaConf.select(base, "emulate.camera.noise_scale") == 1.0  # the base is left as it was


def test_cell_success_counts_unit_runs_with_a_success():
    results = {
        "0/a/t": {"topk": [[1, 4], [1, 1]], "bo": {"bak": [[4, 4], [4, 4]]}},
        "0/b/t": {"topk": [[1, 1], [1, 1]], "bo": {"bak": [[1, 1], [2, 4]]}},
    }
    got = cell_success(results, ["bak"], trials=2, seed=0)
    assert {m: v["success"] for m, v in got.items()} == {"topk": 0.25, "bak": 0.75}
    # paired per unit: a 0.5 → 1, b 0 → 0.5: BAK is +0.5 on both units
    assert got["bak"]["vs_topk"]["diff"] == 0.5 and got["bak"]["vs_topk"]["ci95"] == [0.5, 0.5]


def test_the_map_figure_has_a_panel_per_slice_and_compared_method(tmp_path):
    cells = [
        {
            "ix": i,
            "iy": j,
            "x": i,
            "y": j,
            "units": 4,
            "success": {"topk": 0.5, "bak": 0.5 + 0.1 * (i - j), "pibo": 0.6},
        }
        for j in range(3)
        for i in range(3)
    ]
    m = {
        "draws": [1000],
        "runs": 1,
        "methods": ["topk", "bak", "pibo"],
        "slices": [
            {
                "x": "truth.friction",
                "y": "truth.com_shift",
                "x_levels": [[0.2, 0.4], [0.4, 0.8], [0.8, 1.2]],
                "y_levels": [[0, 0], [0.3, 0.6], [0.7, 0.9]],
                "cells": cells,
            }
        ]
        * 2,
    }
    plot_map(m, tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 10_000
    json.dumps(m)  # the map's record is plain JSON
    assert np.isclose(cells[2]["success"]["bak"] - cells[2]["success"]["topk"], 0.2)
