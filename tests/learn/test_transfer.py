"""The baselines' neighbour arithmetic on constructed cases, and the soft transfer exact against a brute force."""

import numpy as np
import pytest

from bakgrasp.learn.baselines import nearest_labels, prefix_means, verdict
from bakgrasp.learn.dataset import Shards
from bakgrasp.learn.transfer import KS, GraspTransfer, LocalGeometry, _features, choose_knn, local_descriptor


def test_prefix_means_are_the_soft_knn_of_every_k():
    labels = np.array([[[1.0], [3.0], [5.0]], [[0.0], [0.0], [1.0]]])  # [N=2, K=3, C=1], nearest first
    got = prefix_means(labels, [1, 2, 3, 8])
    assert got[1].ravel().tolist() == [1.0, 0.0] and got[2].ravel().tolist() == [2.0, 0.0]
    assert got[3].ravel().tolist() == pytest.approx([3.0, 1 / 3]) and np.array_equal(got[8], got[3])  # K caps k


def test_nearest_labels_merges_lists_by_distance():
    d1, d2 = np.array([[0.1, 0.5]]), np.array([[0.2, 0.3]])
    l1, l2 = np.array([[[1.0], [2.0]]]), np.array([[[3.0], [4.0]]])
    assert nearest_labels([d1, d2], [l1, l2], 3).ravel().tolist() == [1.0, 3.0, 4.0]


def test_verdict_needs_every_interval_for_ahead_and_one_for_behind():
    assert verdict([[0.01, 0.05], [0.02, 0.1]], True) == "ahead"
    assert verdict([[0.01, 0.05], [-0.02, 0.1]], True) == "no difference shown"
    assert verdict([[0.01, 0.05], [-0.2, -0.1]], True) == "behind"
    assert verdict([[-0.05, -0.01]], False) == "ahead"  # an RMSE difference below 0: the predictor is better
    assert verdict([[0.01, 0.05]], False) == "behind"
    assert verdict([None, [0.1, 0.2]], True) == "no difference shown" and verdict([], True) == "no difference shown"


@pytest.fixture(scope="module")
def shards(dataset):
    return Shards(dataset / "data" / "shards")


def test_a_training_object_asked_about_itself_gets_its_own_labels(shards):
    train = shards.split("train")
    tr = GraspTransfer(shards, train, train, d_scale=1.0)
    i = train[1]
    zeta, xi = tr.neighbours(i, (1,))[1]
    rows = shards.rows(i)
    np.testing.assert_array_equal(xi[:, 0], np.asarray(shards.xi[rows]))
    own = np.asarray(shards.zeta[rows])
    np.testing.assert_array_equal(zeta[:, 0][own >= 0], own[own >= 0])


def test_soft_transfer_equals_a_brute_force_over_the_pooled_objects(shards):
    train, test = shards.split("train"), shards.split("test")
    tr = GraspTransfer(shards, train, test, d_scale=1.0, kmax=8)
    i, m, k = test[0], 2, 8
    zeta, xi = tr.neighbours(i, (m,))[m]
    q = _features(shards, i, 1.0).astype(np.float64)
    sim = tr.iou[tr.row[i]]
    for t in [None, *range(6)]:
        ok = [r for r in np.argsort(-sim, kind="stable") if t is None or tr.has_task[r, t]][:m]
        if not ok:
            continue
        objs = [train[r] for r in ok]
        db = np.concatenate([_features(shards, j, 1.0) for j in objs]).astype(np.float64)
        if t is None:
            lab = np.concatenate([np.asarray(shards.xi[shards.rows(j)]) for j in objs])
        else:
            lab = np.concatenate([np.asarray(shards.zeta[shards.rows(j)])[:, t : t + 1] for j in objs]).clip(0, 1)
        dist = ((q[:, None, :] - db[None, :, :]) ** 2).sum(-1)
        order = np.argsort(dist, axis=1, kind="stable")
        want = lab[order[:, :k]].mean(axis=1)
        got = xi.mean(axis=1) if t is None else zeta[:, :, t].mean(axis=1, keepdims=True)
        # grasps the k-th and (k+1)-th neighbours are equally far from (a point's standoffs either side of the
        # query's) may take either: compare the others
        sd = np.take_along_axis(dist, order[:, k - 1 : k + 1], axis=1)
        clear = sd[:, 1] - sd[:, 0] > 1e-9
        assert clear.mean() > 0.5
        np.testing.assert_allclose(got[clear], want[clear], atol=1e-6)


def test_local_descriptor_samples_the_occupancy_around_the_contact():
    vox = np.zeros((20, 20, 20), bool)
    vox[:10] = True  # the half-space u_x < 10 is solid
    T = np.diag([100.0, 100.0, 100.0, 1.0])  # 1 cm cells
    T[:3, 3] = 10.0  # the object frame's origin at the grid's centre
    # a grasp at the boundary approaching along −x (normal +x): the fingers' half (z_g = −n) lies inside
    x = np.array([[0.0, 0, 0, 1, 0, 0, 0.0, 0.02], [-0.04, 0, 0, 1, 0, 0, 0.0, 0.01], [0.06, 0, 0, 1, 0, 0, 0.0, 0.0]])
    d = local_descriptor(vox, T, x, d_scale=10.0, size=0.04, n=5)
    assert d.shape == (3, 126) and d[:, -1].tolist() == pytest.approx([0.2, 0.1, 0.0])
    occ = d[0, :-1].reshape(5, 5, 5)  # axes (x_g, y_g, z_g); z_g = −n points into the solid
    assert occ[:, :, 3:].min() == 1.0 and occ[:, :, :2].max() == 0.0
    assert d[1, :-1].min() == 1.0 and d[2, :-1].max() == 0.0  # deep inside, far outside


def test_the_choice_is_made_on_the_validation_grid(shards):
    train, val = shards.split("train"), shards.split("val")
    tr = GraspTransfer(shards, train, val, d_scale=1.0)
    loc = LocalGeometry(shards, train, d_scale=1.0, seed=0)
    c = choose_knn(tr, loc, shards, val)
    for name in ("grasp_knn", "local_knn"):
        grid = c[name]["grid"]
        assert {g["k"] for g in grid} == set(KS)
        best = min(grid, key=lambda g: g["val_rmse"])
        assert (c[name]["xi"]["k"], c[name]["xi"]["m"]) == (best["k"], best["m"])
