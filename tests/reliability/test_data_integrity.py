"""Data integrity from mesh to model: stale, mixed, non-finite or truncated inputs stop the consumer with
the file named; a failed object's old outputs are removed; strict JSON; files follow the umask."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

from bakgrasp.errors import BadData, MissingInput, StageFailed, StaleInput
from bakgrasp.io import read_json, write_json
from bakgrasp.learn.train import check_finite_loss
from bakgrasp.model import load_model
from bakgrasp.pipeline.evaluate import run_evaluate
from bakgrasp.pipeline.shard import run_shard
from bakgrasp.pipeline.simulate import run_simulate
from bakgrasp.pipeline.train import run_train

from .conftest import base, run_stage


def _tables(tmp):
    return sorted((tmp / "data" / "grasps").glob("*.npz"))


def test_a_failed_object_loses_its_stale_table_and_the_stage_fails(work):
    tmp, compose = work
    first = _tables(tmp)
    assert len(first) == 4
    obj = tmp / "data" / "objects" / "mug_0000.npz"
    obj.write_bytes(obj.read_bytes()[:300])  # the object file breaks; its table is from the earlier run
    with pytest.raises(StageFailed, match=r"1 of 4 objects failed \(sim.max_failed_fraction=0\)"):
        run_simulate(compose("grasp.points=10"))  # other settings: 90 grasps per object
    names = [p.name for p in _tables(tmp)]
    assert "mug_0000.npz" not in names and len(names) == 3, "the failed object's old table is gone"
    rep = read_json(tmp / "reports" / "simulate.json")
    assert rep["failed"][0]["object_id"] == "mug_0000" and "unreadable" in rep["failed"][0]["reason"]
    shard = run_shard(compose("grasp.points=10"))  # only the tables of this run: no mixing of 180 and 90
    assert shard["objects"] == 3 and shard["grasps"] == 3 * 90


def test_shard_refuses_a_table_from_other_settings_naming_it(work):
    tmp, compose = work
    knife = tmp / "data" / "grasps" / "knife_0001.npz"
    old = knife.read_bytes()
    run_simulate(compose("grasp.points=10"))
    knife.write_bytes(old)  # a table from the 180-grasp run among the 90-grasp ones
    with pytest.raises(StaleInput, match=r"knife_0001\.npz: made with other sim/gripper settings"):
        run_shard(compose("grasp.points=10"))


def test_non_finite_xi_is_refused_where_it_is_read(work):
    tmp, compose = work
    path = tmp / "data" / "grasps" / "mug_0001.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["xi"] = np.full_like(arrays["xi"], np.nan)
    np.savez_compressed(path, **arrays)
    with pytest.raises(BadData, match=r"mug_0001\.npz: xi: 540 of 540 values are NaN"):
        run_shard(compose())


def test_non_finite_loss_stops_training_naming_the_batch_objects():
    out = {"loss": torch.tensor(float("nan")), "xi_mse": torch.tensor(float("nan")), "zeta_bce": torch.tensor(0.3)}
    batch = {"object": torch.tensor([2, 0]), "lr": 0.003}
    with pytest.raises(BadData, match=r"non-finite loss .* epoch 4 on a batch of objects \['knife_0000', 'mug_0000'\]"):
        check_finite_loss(out, batch, ["mug_0000", "mug_0001", "knife_0000"], 4)


def test_truncated_shard_array_and_corrupt_model_name_the_file(work):
    tmp, compose = work
    x = tmp / "data" / "shards" / "x.npy"
    x.write_bytes(x.read_bytes()[:1000])
    with pytest.raises(BadData, match=r"shards/x\.npy: unreadable array file"):
        run_train(compose())
    model = tmp / "data" / "model" / "model.pt"
    model.write_bytes(model.read_bytes()[:500])
    with pytest.raises(BadData, match=r"model\.pt: not a loadable bakgrasp model"):
        load_model(model)


def test_evaluate_and_emulate_without_a_model_say_which_file(tmp_path, clean_env):
    for stage in ("evaluate", "emulate"):
        r = run_stage(stage, *base(tmp_path), env=clean_env)
        assert r.returncode == 2, r.stderr[-1500:]
        assert "model.pt is missing: run the train stage first" in r.stderr and "Traceback" not in r.stderr


def test_a_model_trained_on_other_shards_is_refused(work):
    tmp, compose = work
    index = tmp / "data" / "shards" / "index.json"
    data = read_json(index)
    data["params_hash"] = "0" * 16
    write_json(index, data)
    with pytest.raises(StaleInput, match="was trained on other shards"):
        run_evaluate(compose())


def test_missing_inputs_name_the_stage_to_run(tmp_path, clean_env):
    r = run_stage("shard", *base(tmp_path), env=clean_env)
    assert r.returncode == 2 and "run the simulate stage first" in r.stderr
    with pytest.raises(MissingInput):
        from bakgrasp.learn.dataset import Shards

        Shards(tmp_path / "nowhere")


def test_json_is_strict_where_it_is_written_and_read(tmp_path):
    with pytest.raises(ValueError, match=r"out\.json: refusing to write a non-finite number.*first at a\.b\.1"):
        write_json(tmp_path / "out.json", {"a": {"b": [1.0, float("nan")]}})
    assert not (tmp_path / "out.json").exists()
    (tmp_path / "nan.json").write_text('{"x": NaN}')
    with pytest.raises(BadData, match=r"nan\.json: not valid JSON"):
        read_json(tmp_path / "nan.json")


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_outputs_follow_the_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        write_json(tmp_path / "r.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "r.json").stat().st_mode & 0o777 == mode
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": 1}
