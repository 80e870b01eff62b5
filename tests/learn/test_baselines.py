"""Chance levels, the bootstrap and the geometric baseline on constructed cases with known answers."""

import numpy as np
import pytest
from sklearn.metrics import average_precision_score

from bakgrasp.learn.baselines import Ranked, bootstrap_ci, chance, iou_matrix, novelty
from bakgrasp.learn.evaluate import max_f1


def test_ranked_equals_scikit_learn_with_ties_and_weights():
    rng = np.random.default_rng(0)
    y = rng.random(3000) < 0.3
    s = np.round(rng.random(3000) + 0.4 * y, 2)  # many ties
    w = rng.integers(0, 4, 3000).astype(float)
    r = Ranked(y, s)
    f, ap = r.metrics()
    assert f == pytest.approx(max_f1(y, s), abs=1e-12) and ap == pytest.approx(average_precision_score(y, s), abs=1e-12)
    f, ap = r.metrics(w)
    keep = w > 0
    ref = np.repeat(np.arange(3000)[keep], w[keep].astype(int))  # weights = repeated pairs
    assert ap == pytest.approx(average_precision_score(y[ref], s[ref]), abs=1e-12)
    assert f == pytest.approx(max_f1(y[ref], s[ref]), abs=1e-12)
    assert Ranked(np.ones(5), np.arange(5.0)).metrics() == (None, None)


def test_chance_is_the_all_positive_predictor():
    y = np.array([1] * 65 + [0] * 35)
    c = chance(y)
    assert c["MAP"] == pytest.approx(average_precision_score(y, np.ones(100)))
    assert c["maxF1"] == pytest.approx(max_f1(y, np.ones(100))) == pytest.approx(2 * 0.65 / 1.65)


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_more_objects():
    rng = np.random.default_rng(1)
    for n in (10, 200):
        vals = rng.normal(5.0, 1.0, n)
        ci = bootstrap_ci(range(n), lambda w, vals=vals: float(np.average(vals, weights=w)), 400, seed=0)
        assert ci[0] < vals.mean() < ci[1]
        if n == 10:
            wide = ci[1] - ci[0]
    assert ci[1] - ci[0] < wide / 2  # ~ 1/sqrt(n)
    assert bootstrap_ci([0], lambda w: 1.0, 100, 0) is None


def test_iou_and_novelty_on_constructed_grids():
    a = np.zeros((2, 4, 4, 4), bool)
    a[0, :2] = True  # half the grid
    a[1, :, :2] = True  # another half
    b = np.stack([a[0], a[0] | a[1]])
    m = iou_matrix(a, b)
    np.testing.assert_allclose(m, [[1.0, 32 / 48], [16 / 48, 32 / 48]])
    lo = 32 / 48  # the nearest-training IoU of the two test grids: 1 and 2/3
    assert novelty(m.max(1)) == pytest.approx(
        {"iou_q10": lo + 0.1 * (1 - lo), "iou_median": (1 + lo) / 2, "iou_q90": lo + 0.9 * (1 - lo)}
    )
    assert novelty(np.array([0.9, 0.5, 0.7]), ["mug", "pan", "mug"])["by_category"] == pytest.approx(
        {"mug": 0.8, "pan": 0.5}
    )


def test_variants_and_categories_protocols_never_share_with_training():
    from bakgrasp.catalog import VARIANTS
    from bakgrasp.config import defaults
    from bakgrasp.pipeline.shard import ShardError, protocol_split

    ids, cats, vars_ = [], [], []
    for c, vs in VARIANTS.items():
        for k in range(12):
            ids.append(f"{c}_{k:04d}")
            cats.append(c)
            vars_.append(vs[k % len(vs)])
    st = defaults().shard
    for proto in ("variants", "categories"):
        split = protocol_split(ids, cats, vars_, st.replace(split=proto))
        held = {(c, v) if proto == "variants" else c for i, c, v in zip(ids, cats, vars_) if split[i] == "test"}
        seen = {(c, v) if proto == "variants" else c for i, c, v in zip(ids, cats, vars_) if split[i] != "test"}
        assert held and not held & seen
        if proto == "variants":
            assert held == set(st.holdout_variants.items())  # every category with variants holds one out
        else:
            assert held == set(st.holdout_categories)
        assert {split[i] for i in ids} == {"train", "val", "test"}
    obj = protocol_split(ids, cats, vars_, st)
    assert sum(v == "test" for v in obj.values()) == 13 * 2  # 15 % of 12 per category
    with pytest.raises(ShardError, match="no object is held out"):
        protocol_split(ids[:3], cats[:3], ["round"] * 3, st.replace(split="variants", holdout_variants={}))


def test_perceived_labels_are_the_true_parts_away_from_part_boundaries():
    """Points on the true surface at least 4 mm from another part take exactly their face's part's labels."""
    from scipy.spatial import cKDTree

    from bakgrasp import catalog
    from bakgrasp.grasp import sample_surface
    from bakgrasp.learn.perceived import true_labels
    from bakgrasp.objects.ingest import procedural_record

    rec = procedural_record("hammer", 0)
    import trimesh

    mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    pts, _, fid = sample_surface(mesh, 3000, seed=5)
    part = rec.face_part[fid]
    dense, _, dfid = sample_surface(mesh, 40000, seed=6)
    far = np.ones(len(pts), bool)
    for k in np.unique(part):
        other = cKDTree(dense[rec.face_part[dfid] != k])
        far[part == k] = other.query(pts[part == k])[0] > 0.004
    z = true_labels(rec, pts[far], 20000)
    cat = catalog.get("hammer")
    for t in cat.tasks:
        good = np.isin(part[far], [cat.part_id(p) for p in cat.suitable_parts(t)])
        np.testing.assert_array_equal(z[:, catalog.TASK_INDEX[t]], good.astype(np.int8))
    assert far.mean() > 0.5 and (z[:, catalog.TASK_INDEX["pour"]] == -1).all()  # pour does not apply to hammers


def test_task_ranking_on_a_constructed_case():
    """Two objects, two tasks, 40 checked grasps each: grasps 0–19 suit task 0, 20–39 task 1, and the network
    is sure of the task (ζ̂ 0.9 / 0.6) but ranks ξ̂2 the same for both tasks, best on grasps 20–39. The
    paper's order (ζ̂ > 0.5, then ξ̂2) gives both tasks the same top 10, on task 1's parts: task 0 scores 0,
    the overlap is 1. ζ̂ · ξ̂2 puts each task's own grasps first: 1 and 1, overlap 0."""
    from types import SimpleNamespace

    from bakgrasp.learn.evaluate import task_ranking
    from bakgrasp.sim.kinematic import GRASP

    n = 40
    zeta = np.full((n, 6), -1, dtype=np.int8)
    zeta[:, 0] = np.r_[np.ones(20), np.zeros(20)]
    zeta[:, 1] = 1 - zeta[:, 0]
    z_hat = np.zeros((n, 6))
    z_hat[:, 0] = np.where(zeta[:, 0] == 1, 0.9, 0.6)
    z_hat[:, 1] = np.where(zeta[:, 1] == 1, 0.9, 0.6)
    xi_hat = np.zeros((n, 3))
    xi_hat[:, 1] = np.r_[np.linspace(0.5, 0.6, 20), np.linspace(0.7, 0.8, 20)]
    ob = {"zeta": zeta, "outcome": np.full(n, GRASP), "pred": {"network": (z_hat, xi_hat)}}
    out = task_ranking([ob, ob], SimpleNamespace(bootstrap=200, seed=0), min_candidates=5)
    s = out["suitable_top10"]
    assert s["handover"]["xi2"]["mean"] == 0.0 and s["screw"]["xi2"]["mean"] == 1.0
    assert s["handover"]["zeta_xi2"]["mean"] == 1.0 and s["screw"]["zeta_xi2"]["mean"] == 1.0
    assert s["handover"]["chance"] == 0.5 and s["handover"]["xi2"]["objects"] == 2
    assert out["overlap_top10"]["xi2"]["mean"] == 1.0 and out["overlap_top10"]["zeta_xi2"]["mean"] == 0.0
