"""The ``shard`` stage: the dataset split by object and stored once, for memory-mapped training.

Split (``shard.split``, the evaluation protocol): ``objects`` (the paper's) — per category, the objects
(sorted by id) are shuffled with a seeded generator and cut into train / val / test by ``shard.fractions``
(default 70/15/15), every split getting at least one object of every category that has three or more (with
two: one train, one test); ``variants`` — every object of a category's held-out structural variant
(``shard.holdout_variants``) is test, the rest train / val; ``categories`` — every object of the held-out
categories (``shard.holdout_categories``) is test, the rest train / val.  Never a grasp of one object in
two splits; under ``variants`` / ``categories`` never a variant / category in both training and test.

Folder ``data/shards/`` (every file written atomically):

=====================  ==============  ====================================================
file                   dtype / shape   meaning
=====================  ==============  ====================================================
voxels.npy             uint8 [M,D,D,D] each object's occupancy grid, once (``np.load(mmap_mode="r")``)
x.npy                  float32 [N,8]   all grasps (p, n, ψ, d) in the object frame, object-major
xi.npy                 float32 [N,3]   ξ1–ξ3
zeta.npy               int8 [N,6]      task suitability (−1 = task does not apply)
outcome.npy            int8 [N]        simulation outcome code
contact_unsuitable.npy int8 [N,6]      a contact on a part the task must avoid (−1 masked)
index.json             —               objects [{object_id, category, variant, split, start, stop,
                                       transform}], tasks, splits {name: count}, params_hash,
                                       grasps_settings_hash, resolution, tables {file: sha256/16
                                       of the grasp table read}, files {npy: sha256/16}: checked
                                       on every load (a swapped array is refused)
=====================  ==============  ====================================================

Every table is checked against ``data/grasps/manifest.json`` (:func:`read_table`): one made with other
sim settings, for another version of its object, with another grasp count, or holding NaN/inf or ξ
outside [0, 1] stops the stage with the file named — tables are never mixed.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from .. import catalog
from ..config import settings
from ..errors import BadData, ConfigError, MissingInput, StaleInput
from ..io import file_sha, read_json, require_finite, write_json, write_npy
from ..objects.store import ObjectRecord
from .metrics import shard_metrics, write_metrics
from .stage import code_fingerprint, provenance, section_hash
from .tracking import stage_run

log = logging.getLogger(__name__)
SPLITS = ("train", "val", "test")
ARRAYS = {"x": np.float32, "xi": np.float32, "zeta": np.int8, "outcome": np.int8, "contact_unsuitable": np.int8}
PARAMS = ("shard", "paths")


class ShardError(ConfigError):
    pass


def split_objects(
    object_ids: list[str], categories: list[str], fractions: tuple[float, float, float], seed: int
) -> dict[str, str]:
    """object_id → split, stratified by category (seeded; see the module docstring)."""
    f = np.asarray(fractions, dtype=float)
    if f.shape != (3,) or (f < 0).any() or not np.isclose(f.sum(), 1.0):
        raise ShardError(f"shard.fractions={list(fractions)} must be three non-negative numbers summing to 1")
    by_cat: dict[str, list[str]] = defaultdict(list)
    for oid, cat in zip(object_ids, categories):
        by_cat[cat].append(oid)
    out: dict[str, str] = {}
    for cat in sorted(by_cat):
        ids = sorted(by_cat[cat])
        rng = np.random.default_rng(
            [
                int(seed),
                catalog.CATEGORY_NAMES.index(cat) if cat in catalog.CATEGORY_NAMES else len(catalog.CATEGORY_NAMES),
            ]
        )
        ids = [ids[i] for i in rng.permutation(len(ids))]
        n = len(ids)
        n_val, n_test = int(round(f[1] * n)), int(round(f[2] * n))
        if n >= 3:  # every split gets one of the category
            n_val, n_test = max(n_val, 1 if f[1] > 0 else 0), max(n_test, 1 if f[2] > 0 else 0)
            while n - n_val - n_test < 1:
                if n_val >= n_test and n_val > 1:
                    n_val -= 1
                else:
                    n_test -= 1
        elif n == 2 and f[2] > 0:  # too few for three splits: one to train, one held out for testing
            n_val, n_test = 0, 1
        n_train = n - n_val - n_test
        for k, oid in enumerate(ids):
            out[oid] = "train" if k < n_train else "val" if k < n_train + n_val else "test"
    return out


def protocol_split(object_ids: list[str], categories: list[str], variants: list[str], st: Any) -> dict[str, str]:
    """object_id → split under the protocol ``st.split`` (module docstring): ``objects`` is
    :func:`split_objects`; ``variants`` puts every object of a category's held-out variant in test and splits
    the rest train / val; ``categories`` does the same with whole held-out categories."""
    fr = tuple(float(f) for f in st.fractions)
    if st.split == "objects":
        return split_objects(object_ids, categories, fr, int(st.seed))
    if st.split == "variants":
        held = [st.holdout_variants.get(c) == v for c, v in zip(categories, variants)]
    else:
        held = [c in st.holdout_categories for c in categories]
    if not any(held):
        raise ShardError(
            f"shard.split={st.split}: no object is held out (shard.holdout_{st.split} matches none "
            "of the ingested objects)"
        )
    rest = [k for k, h in enumerate(held) if not h]
    tv = fr[0] + fr[1]
    out = split_objects(
        [object_ids[k] for k in rest], [categories[k] for k in rest], (fr[0] / tv, fr[1] / tv, 0.0), int(st.seed)
    )
    out.update({object_ids[k]: "test" for k, h in enumerate(held) if h})
    return out


def shard_hash(cfg: Any, inputs: list[str]) -> str:
    return section_hash(cfg, ("shard", "seed"), extra=[inputs, code_fingerprint("pipeline/shard.py")])


def read_table(path: Path, settings_hash: str, object_hash: str, grasps: int) -> dict[str, np.ndarray]:
    """One grasp table, checked against the simulate manifest: made with the run's settings, for the object
    file on disk, with the run's grasp count, every array the same length, finite and in range."""
    try:
        with np.load(path, allow_pickle=False) as z:
            got = (str(z["settings_hash"]), str(z["object_hash"]))
            arr = {k: np.asarray(z[k], dtype=dt) for k, dt in ARRAYS.items()}
    except Exception as exc:  # noqa: BLE001 — truncated, foreign, a key missing
        raise BadData(
            f"{path}: unreadable grasp table ({type(exc).__name__}: {exc}); run the simulate stage again"
        ) from exc
    if got[0] != settings_hash:
        raise StaleInput(
            f"{path}: made with other sim/gripper settings than the simulate run's "
            f"({got[0]} vs {settings_hash}); run the simulate stage again"
        )
    if got[1] != object_hash:
        raise StaleInput(
            f"{path}: made for another version of its object file ({got[1]} vs {object_hash}); "
            "run the simulate stage again"
        )
    n = len(arr["x"])
    if n != grasps:
        raise StaleInput(f"{path}: {n} grasps where the simulate run made {grasps} per object")
    bad = [k for k, v in arr.items() if len(v) != n]
    if bad or arr["zeta"].shape[1:] != (len(catalog.TASKS),) or arr["x"].shape[1:] != (8,):
        raise BadData(f"{path}: inconsistent arrays {bad or ['zeta' if arr['x'].shape[1:] == (8,) else 'x']}")
    require_finite(f"{path}: x", arr["x"])
    require_finite(f"{path}: xi", arr["xi"], 0.0, 1.0)
    return arr


def run_shard(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    data = Path(cfg.paths.data)
    obj_dir, grasp_dir, out = data / "objects", data / "grasps", data / "shards"
    t0 = time.perf_counter()
    with stage_run("shard", cfg, PARAMS) as run:
        manifest = read_json(grasp_dir / "manifest.json") if (grasp_dir / "manifest.json").is_file() else None
        if manifest is None or not manifest["tables"]:
            raise MissingInput(f"no grasp tables listed in {grasp_dir / 'manifest.json'}: run the simulate stage first")
        recs, arrays, tables = [], {k: [] for k in ARRAYS}, {}
        for t in sorted(manifest["tables"], key=lambda t: t["file"]):  # object-id order, whatever made them
            rec = ObjectRecord.load(obj_dir / f"{t['object_id']}.npz")
            arr = read_table(
                grasp_dir / t["file"], manifest["settings_hash"], rec.params_hash, int(manifest["grasps_per_object"])
            )
            tables[t["file"]] = file_sha(grasp_dir / t["file"])
            recs.append(rec)
            for k in ARRAYS:
                arrays[k].append(arr[k])
        split = protocol_split(
            [r.object_id for r in recs], [r.category for r in recs], [r.variant for r in recs], cfg.shard
        )
        starts = np.cumsum([0] + [len(a) for a in arrays["x"]])
        objects = [
            dict(
                object_id=r.object_id,
                category=r.category,
                variant=r.variant,
                split=split[r.object_id],
                start=int(starts[i]),
                stop=int(starts[i + 1]),
                transform=np.asarray(r.voxel_transform).tolist(),
                labelled=bool(r.labelled),
                radius=float(np.linalg.norm(r.vertices, axis=1).max()),
            )
            for i, r in enumerate(recs)
        ]
        out.mkdir(parents=True, exist_ok=True)
        write_npy(out / "voxels.npy", np.stack([np.asarray(r.voxels, dtype=np.uint8) for r in recs]))
        for k in ARRAYS:
            write_npy(out / f"{k}.npy", np.concatenate(arrays[k]))
        counts = {s: sum(o["split"] == s for o in objects) for s in SPLITS}
        inputs = [manifest["settings_hash"], *(r.params_hash for r in recs), tables]  # content digests
        index = dict(
            objects=objects,
            tasks=list(catalog.TASKS),
            splits=counts,
            protocol=cfg.shard.split,
            params_hash=shard_hash(cfg, inputs),
            grasps_settings_hash=manifest["settings_hash"],
            resolution=int(recs[0].voxels.shape[0]),
            failed_upstream=manifest.get("failed", []),
            tables=tables,
            files={f"{k}.npy": file_sha(out / f"{k}.npy") for k in ("voxels", *ARRAYS)},
        )
        write_json(out / "index.json", index)
        report = dict(
            objects=len(objects),
            grasps=int(starts[-1]),
            splits=counts,
            protocol=cfg.shard.split,
            categories={s: sorted({o["category"] for o in objects if o["split"] == s}) for s in SPLITS},
            seconds=time.perf_counter() - t0,
            provenance=provenance(cfg, ["shard"], {"shard.seed": cfg.shard.seed}, "float64"),
        )
        write_json(Path(cfg.paths.reports) / "shard.json", report)
        write_metrics(cfg.paths.reports, "shard", shard_metrics(report))
        run.log_metrics(
            {"objects": len(objects), "grasps": int(starts[-1]), **{f"objects_{s}": c for s, c in counts.items()}}
        )
    log.info("shard: %d objects (%s), %d grasps", len(objects), counts, starts[-1])
    return report
