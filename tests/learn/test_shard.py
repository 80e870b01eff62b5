"""The split by object and the shard files."""

import numpy as np
import pytest

from bakgrasp.io import read_json
from bakgrasp.learn.dataset import Shards
from bakgrasp.pipeline.shard import ShardError, split_objects


def test_split_never_shares_an_object_and_covers_every_category():
    ids = [f"{c}_{i:04d}" for c in ("mug", "knife", "pan") for i in range(7)]
    cats = [i.rsplit("_", 1)[0] for i in ids]
    a = split_objects(ids, cats, (0.7, 0.15, 0.15), seed=3)
    assert set(a) == set(ids)  # one split per object, by construction of the mapping
    for split in ("train", "val", "test"):
        assert {c for i, c in zip(ids, cats) if a[i] == split} == {"mug", "knife", "pan"}
    assert sum(v == "train" for v in a.values()) == 15  # 5 of 7 per category
    assert a == split_objects(list(reversed(ids)), list(reversed(cats)), (0.7, 0.15, 0.15), seed=3)
    assert a != split_objects(ids, cats, (0.7, 0.15, 0.15), seed=4)
    small = split_objects(["mug_0", "mug_1", "mug_2"], ["mug"] * 3, (0.7, 0.15, 0.15), seed=0)
    assert sorted(small.values()) == ["test", "train", "val"]
    assert sorted(split_objects(["pan_0", "pan_1"], ["pan"] * 2, (0.7, 0.15, 0.15), seed=0).values()) == [
        "test",
        "train",
    ]
    with pytest.raises(ShardError, match="fractions"):
        split_objects(ids, cats, (0.7, 0.2, 0.2), seed=0)


def test_shard_files_hold_every_grasp_once_by_object(dataset):
    s = Shards(dataset / "data" / "shards")
    rep = read_json(dataset / "reports" / "shard.json")
    assert rep["objects"] == 9 and rep["grasps"] == 9 * 360 and rep["splits"] == {"train": 3, "val": 3, "test": 3}
    assert s.voxels.shape == (9, 50, 50, 50) and s.x.shape == (9 * 360, 8)
    assert isinstance(s.voxels, np.memmap)
    starts = [o["start"] for o in s.objects]
    assert starts == sorted(starts) and s.objects[-1]["stop"] == len(s.x)
    for split in ("train", "val", "test"):
        assert {s.objects[i]["category"] for i in s.split(split)} == {"mug", "hammer", "knife"}
    with np.load(dataset / "data" / "grasps" / f"{s.objects[4]['object_id']}.npz") as z:
        np.testing.assert_array_equal(s.x[s.rows(4)], z["x"])
        np.testing.assert_array_equal(s.zeta[s.rows(4)], z["zeta"])
