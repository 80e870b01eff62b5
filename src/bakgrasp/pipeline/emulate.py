"""The ``emulate`` stage: the paper's robot experiments (Sec. 4.2–4.4) in the emulated cell.

Per draw of ``emulate.study`` (its ``dev_seeds`` or ``report_seeds``: :mod:`.study`) and pair of
``emulate.pairs`` — a *unit* — in a fresh cell (so a unit's result does not depend on what ran before
it): the EOD instance (the paper's variant, or with ``study.eod: heldout`` its category's held-out
variant) with its hidden physics is dropped on the table (seeded by draw and object, so both tasks of an
object see the same scene), one noisy depth image, perception + CNN scoring (timed), the top-10
experiment and BO with each method, ``runs`` times each, the object re-placed before every execution.
Each unit's result is written atomically to ``data/emulate/pairs/<draw>/<object>__<task>.json`` with the
hash of everything that made it; a rerun reuses valid ones (a killed stage resumes).  Reports (:mod:`.report`):

* ``reports/emulate.json`` — ``{topk{unit:[[scores] per run]}, bo{unit:{method:[mean best so far per
  trial]}}, success_rate{topk, <methods>}, perception_seconds{...}}``; success = a 4 within the trials;
* ``reports/emulate/summary.json`` — the study's statistics (:func:`.study.study_summary`; ``primary``: the
  declared primary hypothesis's test), the seeds that made it, the EOD instances' novelty (nearest-training
  voxel IoU), ``provenance``; ``reports/emulate/units.csv`` — the per-unit results (:func:`unit_rows`);
* ``reports/emulate/topk.md`` — the paper's table layout, scores per trial;
* ``reports/emulate/bo_curves.png`` (+ ``bo_curves.csv``, the mean best score so far per trial and method) —
  top-10's curve, then each BO method's difference from it per unit with a 95 % band (small multiples);
* ``reports/emulate/snapshots/`` — RGB renders of executed grasps.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..catalog import EOD, parse_pairs
from ..config import settings
from ..emulate.cell import SCORE_NAMES, Cell
from ..emulate.eod import instance, sample_physics
from ..emulate.experiments import PairRunner, run_bo, run_topk
from ..emulate.report import save_snapshot, summarise, write_reports
from ..emulate.study import first_success, first_successes, replacement, study_summary
from ..errors import StaleInput
from ..io import load_npy, read_json, write_csv, write_json
from ..learn.baselines import iou_matrix
from ..learn.dataset import load_index
from ..model import load_model, pick_device
from ..objects.voxels import voxelize
from ..parallel import make_executor, run_map
from ..pinhole import camera_pose
from ..planner import Planner
from ..planner.observation import DepthFrame
from ..planner.perception import PerceptionSettings, score, segment
from ..schema import GripperSpec
from ..sim.camera import add_noise, render
from ..sim.world import world as sim_world
from .metrics import emulate_metrics, write_metrics
from .stage import code_fingerprint, provenance, section_hash
from .tracking import stage_run

log = logging.getLogger(__name__)
# the keys the stage reads (dvc.yaml declares exactly these; a unit's hash covers them but ``paths``): of ``bo``
# only the engine's settings — the sessions set their own trials and n_init, take the planner session's
# lengthscale priors, and never read bo.runs/methods/phi_study, so a BO-benchmark sweep does not rerun them
PARAMS = (
    "seed",
    *(
        f"emulate.{k}" for k in ("pairs", "snapshots", "device", "truth", "camera", "cell", "experiments", "study")
    ),  # not the map's or the ladder's settings (emulate.sensitivity, emulate.fidelity): they change no unit
    "perception",
    "gripper",
    "planner.seed",
    "planner.session.lengthscale",
    "planner.session.lengthscales",
    "planner.session.phi_lengthscale",
    "bo.acquisition",
    "bo.ucb_beta",
    "bo.p",
    "bo.engine",
    "bo.fit",
    "bo.acq_opt",
    "bo.prior",
    "bo.ties",
    "shard.holdout_variants",
    "voxel.resolution",
    "voxel.padding",
    "paths",
)
CODE = (
    *(f"emulate/{m}.py" for m in ("cell", "decompose", "eod", "experiments", "motion", "study")),
    "pipeline/emulate.py",
    "planner",
    "model.py",
    "objects",  # the EOD instances' shapes
    "sim/simulate.py",  # the part lookup
    "sim/world.py",
    "grasp.py",
    "schema.py",
    "catalog.py",
    "pinhole.py",
    "sim/camera.py",
    "sim/gripper.py",
    "sim/kinematic.py",
    "sim/sweep.py",
    "bo/engine.py",
    "bo/kernels.py",
    "bo/domains.py",
)  # not report.py


def stage_settings(cfg: Any) -> dict[str, Any]:
    """The stage's typed sections, and the pairs it runs (checked against the EOD table)."""
    e = cfg.emulate
    return dict(
        pairs=parse_pairs(e.pairs),
        cell=e.cell,
        camera=e.camera,
        perception=cfg.perception,
        experiments=e.experiments,
        session=cfg.planner.session,
        bo=cfg.bo,
        seed=cfg.seed,
        truth=e.truth,
        snapshots=e.snapshots,
        device=e.device,
        study=e.study,
        holdout=dict(cfg.shard.holdout_variants),
    )


def eod_variant(st: dict, name: str) -> str | None:
    """The variant an EOD object is drawn as: its category's held-out one with ``study.eod: heldout``."""
    return st["holdout"].get(EOD[name].category) if st["study"].eod == "heldout" else None


def pair_seed(seed: int, name: str, task: str = "") -> int:
    return int(np.random.SeedSequence([seed, *map(ord, name), 0, *map(ord, task)]).generate_state(1)[0])


def perceive_unit(planner: Planner, depth: np.ndarray, st: dict, seed: int, task: str):
    """(perception scored for ``task``, its frame) of a unit's depth image, as the robot sees it."""
    cam = st["camera"]
    per, F = planner.perceive(DepthFrame(depth, cam.intrinsics, camera_pose(cam.eye, cam.target)), seed)
    score(per, planner.model, task, planner.space, planner.device)
    return per, F


def unit_scene(st: dict, spec: GripperSpec, name: str, draw: int, meshes: Path, max_standoff: float):
    """(a fresh cell with the unit's EOD instance dropped on the table with its hidden physics, the
    instance, its physics, one noisy depth image) — seeded by draw and object, so both tasks of an object
    see the same scene.  The caller closes the cell."""
    obj = EOD[name]
    rec = instance(name, draw, eod_variant(st, name))
    rng = np.random.default_rng(pair_seed(draw, name))
    truth = st["truth"]
    phys = sample_physics(
        obj,
        rec.vertices,
        rec.faces,
        rec.face_part,
        rec.part_names,
        rng,
        truth.friction,
        truth.mass_scale,
        truth.com_shift,
    )
    cell = Cell(spec, st["cell"], meshes, max_standoff)
    try:
        cell.load_object(
            name, obj.category, rec.vertices, rec.faces, rec.face_part, rec.part_names, phys, rng, rgba=obj.rgba
        )
        depth = add_noise(render(cell.p, cell.cid, st["camera"]), st["camera"], rng)
    except BaseException:
        cell.close()
        raise
    return cell, rec, phys, depth


def unit_runner(
    cell: Cell, per, planner: Planner, name: str, task: str, st: dict, spec: GripperSpec, draw: int
) -> PairRunner:
    """The unit's executions on ``cell`` as the robot runs them: the object re-placed before every one
    (:func:`.study.replacement`, seeded by draw, pair, run and trial)."""
    pl = st["study"].placement
    return PairRunner(
        cell,
        per,
        task,
        spec,
        sim_world(),
        planner.space.max_standoff,
        st["perception"],
        st["experiments"].reject_infeasible,
        placement=lambda r, t: replacement(draw, f"{name}/{task}", r, t, pl.xy, pl.yaw),
    )


def emulate_pair(
    cell: Cell, planner: Planner, name: str, task: str, depth: np.ndarray, st: dict, spec: GripperSpec, draw: int
) -> tuple[dict[str, Any], list]:
    """Perception, top-10 and BO for one unit (draw, pair) on the scene already in ``cell``: the planner on
    the depth image, then the top-10 and one grasp session executed on the cell, as a robot would, the
    object re-placed before every execution (:func:`.study.replacement`)."""
    seed = pair_seed(draw, name, task)
    per, F = perceive_unit(planner, depth, st, seed, task)
    runner = unit_runner(cell, per, planner, name, task, st, spec, draw)
    cand = planner.pool(per)
    out: dict[str, Any] = {
        "perception_seconds": per.seconds,
        "candidates": int(len(per.candidates)),
        "kept": int(per.keep.sum()),
        "suitable": int(len(cand)),
        "cloud_points": per.cloud_points,
    }
    ex = st["experiments"]
    if len(cand) == 0:
        out.update(
            topk=[[0.0] * ex.topk] * ex.runs,
            bo={m: [[0.0] * ex.trials] * ex.runs for m in ex.methods},
            note="every candidate collides with the table",
        )
        return out, []
    out["topk"] = run_topk(runner, planner, per, F, task, ex.topk, ex.plan_filter, ex.runs)
    bo, traces = run_bo(runner, planner, per, F, task, st["experiments"], st["session"], seed)
    out["bo"] = {m: v.tolist() for m, v in bo.items()}
    out["bo_trace"] = traces  # per method and run: kernel, candidate, grasp and score of every trial
    out["executions"] = len(runner.log)
    # every distinct execution: world-frame grasp (p, n, ψ, d), palm offset, score, why
    out["log"] = [
        {
            "grasp": np.round(x, 5).tolist(),
            "palm_offset": round(float(s), 5),
            "score": float(a.score),
            "reason": a.reason,
        }
        for x, s, a in runner.log
    ]
    out["reasons"] = {}
    for _, _, a in runner.log:
        key = SCORE_NAMES[int(np.floor(a.score))] + (f": {a.reason.split(' at ')[0]}" if a.reason else "")
        out["reasons"][key] = out["reasons"].get(key, 0) + 1
    return out, runner.log


def check_heldout(data: Path, meta: dict) -> None:
    """``study.eod: heldout`` needs a network that never saw the held-out variants: shards of the
    ``variants`` protocol, and the model trained on them."""
    index = load_index(data / "shards")
    if index.get("protocol") != "variants":
        raise StaleInput(
            f"emulate.study.eod=heldout: {data / 'shards'} is split by {index.get('protocol', 'objects')!r}; "
            "the held-out variants were in training (run shard and train with shard.split=variants)"
        )
    if meta.get("shards_hash") not in (None, index["params_hash"]):
        raise StaleInput(f"{data / 'model'}: the model was trained on other shards than {data / 'shards'}")


_TRAIN_GRIDS: dict[tuple, np.ndarray] = {}  # per worker process: the training objects' grids of a shard folder


class NoveltyProbe:
    """The nearest training object's voxel IoU of an EOD instance (its principal frame, voxelised like the
    training set): how new the robot's object is to the network (``None`` without shards).  The training
    grids are read once per process (the index and ``voxels.npy`` only), not per unit."""

    def __init__(self, shards: Path, resolution: int, padding: int):
        self.folder, self.resolution, self.padding = Path(shards), int(resolution), int(padding)

    def _train_grids(self) -> np.ndarray | None:
        index = self.folder / "index.json"
        if not index.is_file():
            return None
        key = (str(self.folder), index.stat().st_mtime_ns)
        if key not in _TRAIN_GRIDS:
            train = [k for k, o in enumerate(load_index(self.folder)["objects"]) if o["split"] == "train"]
            _TRAIN_GRIDS.clear()
            _TRAIN_GRIDS[key] = np.asarray(load_npy(self.folder / "voxels.npy")[train]) > 0
        return _TRAIN_GRIDS[key]

    def __call__(self, inst) -> float | None:
        grids = self._train_grids()
        if grids is None:
            return None
        grid, _ = voxelize(inst.canonical, inst.faces, self.resolution, self.padding)
        return round(float(iou_matrix(grid[None] > 0, grids).max()), 4)


def unit_rows(results: dict[str, dict], methods: list[str]) -> list[dict[str, Any]]:
    """The study's per-unit results, one row per unit, method and run: the trial of the first Success (0:
    none) and the best score within the trials (``units.csv``, beside ``summary.json``)."""
    rows = []
    for key, r in results.items():
        for m in methods:
            for run, scores in enumerate(r["topk"] if m == "topk" else r["bo"][m]):
                best = max(scores, default=0.0)
                rows.append(
                    {"unit": key, "method": m, "run": run, "first_success": first_success(scores), "best": best}
                )
    return rows


def write_study(path: Path, results: dict[str, dict], st: dict, prov: dict[str, Any]) -> dict[str, Any]:
    """``summary.json``: the pre-registered seeds, which of them made this run, the study's statistics over
    its units (:func:`.study.study_summary`, the declared primary hypothesis's test included) and
    ``provenance``; ``units.csv`` beside it (:func:`unit_rows`)."""
    ex, study = st["experiments"], st["study"]
    methods = ["topk", *ex.methods]
    pairs = [k.split("/", 1)[1] for k in results]  # "draw/object/task" → its pair
    stats = study_summary(
        first_successes(results, methods), ex.trials, int(st["seed"]), pairs=pairs, primary=study.primary
    )
    nov = {}
    for r in results.values():
        if r.get("novelty") is not None:
            nov.setdefault(f"{r['object']} ({r['variant']})", []).append(r["novelty"])
    out = {
        "dev_seeds": list(study.dev_seeds),
        "report_seeds": list(study.report_seeds),
        "seeds": study.seeds,
        "draws": list(study.draws),
        "eod": study.eod,
        "placement": study.placement.to_dict(),
        "pairs": [f"{n}/{t}" for n, t in st["pairs"]],
        "runs": ex.runs,
        "trials": ex.trials,
        **stats,
        "eod_novelty": {
            k: {"median": round(float(np.median(v)), 4), "max": round(float(np.max(v)), 4)}
            for k, v in sorted(nov.items())
        },
        "provenance": prov,
    }
    write_json(path, out)
    if results:
        write_csv(path.with_name("units.csv"), unit_rows(results, methods))
    return out


def warm_up(ps: PerceptionSettings) -> None:
    """Import open3d and run its plane fit once, so the timed perception excludes one-off start-up."""
    rng = np.random.default_rng(0)
    pts = np.concatenate(
        [np.c_[rng.uniform(-0.3, 0.3, (2000, 2)), np.zeros(2000)], rng.uniform(-0.02, 0.02, (200, 3)) + [0, 0, 0.05]]
    )
    segment(pts, ps, 0)


def run_emulate(cfg: Any) -> dict[str, Any]:
    cfg = settings(cfg)
    with stage_run("emulate", cfg, PARAMS) as run:
        model = Path(cfg.paths.model)
        if model.is_file():  # missing: run_units says so
            run.link_model(model, cfg)
        summary = emulate(cfg, run)
    log.info(
        "emulate: success within %d trials: %s",
        cfg.emulate.experiments.trials,
        ", ".join(f"{m} {100 * v:.1f} %" for m, v in summary["success_rate"].items()),
    )
    return summary


_PLANNER: dict[tuple, Planner] = {}  # per worker process: the planner of a (model file, digest, settings)


def pair_planner(cfg: Any, model_path: Path) -> Planner:
    """The planner the emulated robot uses: the trained model with the cell's perception (its workspace) and
    the experiments' candidate pool — loaded once per process."""

    stamp = model_path.stat().st_mtime_ns if model_path.is_file() else None  # missing: load_model says so
    key = (str(model_path), stamp, section_hash(cfg, ("emulate", "perception")))
    if key not in _PLANNER:
        device = pick_device(cfg.emulate.device)
        model, meta = load_model(model_path, device)
        model.requires_grad_(False)
        settings = cfg.planner.replace(min_candidates=cfg.emulate.experiments.min_candidates)
        _PLANNER.clear()
        _PLANNER[key] = Planner(model, meta, model_path, cfg.perception, cfg.gripper, settings, cfg.bo, device)
    return _PLANNER[key]


def emulate_unit(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: one pair in a fresh cell (a pair's result never depends on what ran before it, so a resume
    equals a full run), written atomically to its file; both tasks of an object see the same drop, hidden
    physics and depth image (seeded by name)."""
    cfg, (name, task), draw = job["cfg"], job["pair"], int(job["draw"])
    st = stage_settings(cfg)
    spec = cfg.gripper
    planner = pair_planner(cfg, job["model"])
    warm_up(st["perception"])
    cell, rec, phys, depth = unit_scene(st, spec, name, draw, job["meshes"], planner.space.max_standoff)
    try:
        res, runlog = emulate_pair(cell, planner, name, task, depth, st, spec, draw)
        res.update(
            params_hash=job["hash"],
            object=name,
            task=task,
            category=EOD[name].category,
            draw=draw,
            variant=rec.variant,
            novelty=job["novelty"](rec),
            physics={"mass": phys.mass, "friction": phys.friction, "com": phys.com.tolist()},
        )
        # a snapshot of the pair's best executed grasp, kept with the pair's result (resume keeps it)
        done = sorted((r for r in runlog if r[2].score >= 1.0), key=lambda r: -r[2].score)
        if done and st["snapshots"] > 0:
            x, s, a = done[0]
            shot = Path(job["snapshots"]) / f"{draw}__{name}__{task}.png"
            save_snapshot(
                cell.snapshot(st["camera"], x, s, a.joints, spec.stroke * 0.6),
                shot,
                f"{name} / {task} / draw {draw} / score {a.score:.0f}",
            )
            res["snapshot"] = {"file": shot.name, "score": float(a.score)}
        write_json(job["out"], res)
    finally:
        cell.close()
    return res


def run_units(
    cfg: Any, folder: Path, desc: str = "emulate", worker=None, draws=None, keys: tuple = (), code: tuple = ()
) -> tuple[dict[str, dict], dict, Planner]:
    """(results by "draw/object/task", the stage settings, the planner): every unit of ``draws`` (the
    configured ones) and the pairs run by ``worker`` (:func:`emulate_unit`), reusing
    ``folder/pairs/<draw>/<object>__<task>.json`` made with the same params (the stage's and ``keys``) and
    code (the stage's and ``code``)."""
    data = Path(cfg.paths.data)
    st = stage_settings(cfg)
    model_path = Path(cfg.paths.model)
    planner = pair_planner(cfg, model_path)  # checks the model here, before any work
    if planner.model.cfg.resolution != cfg.perception.resolution:
        raise StaleInput(
            f"{model_path} takes {planner.model.cfg.resolution}³ grids, "
            f"perception.resolution={cfg.perception.resolution}"
        )
    study = st["study"]
    if study.eod == "heldout":
        check_heldout(data, planner.meta)
    want = section_hash(cfg, (*PARAMS, *keys), extra=[code_fingerprint(*CODE, *code), planner.digest])  # + weights
    out_dir = folder / "pairs"
    results: dict[str, dict] = {}
    snap_dir = folder / "snapshots"
    novelty = NoveltyProbe(data / "shards", cfg.voxel.resolution, cfg.voxel.padding)
    jobs = []
    draws = list(study.draws if draws is None else draws)
    units = [(draw, name, task) for draw in draws for name, task in st["pairs"]]
    for draw, name, task in units:
        path = out_dir / str(draw) / f"{name}__{task}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            try:
                prev = read_json(path)
                if prev.get("params_hash") == want:
                    results[f"{draw}/{name}/{task}"] = prev
                    continue
            except ValueError:  # BadData: a truncated or foreign pair file
                log.warning("emulate: %s is unreadable; redoing it", path)
        jobs.append(
            {
                "cfg": cfg,
                "pair": (name, task),
                "draw": draw,
                "model": model_path,
                "hash": want,
                "out": path,
                "meshes": data / "emulate" / "meshes",
                "snapshots": snap_dir,
                "novelty": novelty,
            }
        )  # meshes shared
    log.info("%s: %d units (draw × pair) to run, %d reused; draws %s", desc, len(jobs), len(results), draws)
    for job, res in zip(jobs, run_map(make_executor(cfg), worker or emulate_unit, jobs, desc=desc) if jobs else []):
        results[f"{job['draw']}/{job['pair'][0]}/{job['pair'][1]}"] = res
    return {f"{d}/{n}/{t}": results[f"{d}/{n}/{t}"] for d, n, t in units}, st, planner  # the configured order


def emulate(cfg: Any, run) -> dict[str, Any]:
    data, reports = Path(cfg.paths.data), Path(cfg.paths.reports)
    results, st, planner = run_units(cfg, data / "emulate")
    snap_dir = data / "emulate" / "snapshots"
    summary = summarise(results, st["experiments"], st["seed"], planner.space.standoff_range[1])
    prov = provenance(cfg, PARAMS, {"draws": list(st["study"].draws)}, "float32")
    write_reports(reports, {**summary, "provenance": prov}, results, snap_dir, st)
    summary_json = write_study(reports / "emulate" / "summary.json", results, st, prov)
    write_metrics(reports, "emulate", emulate_metrics(summary_json))
    run.log_metrics({f"success_{m}": v for m, v in summary["success_rate"].items()})
    run.log_metrics({"perception_seconds_mean": summary["perception_seconds"]["mean"]})
    for t in range(len(summary["mean_best"].get("bak", []))):
        run.log_metrics({f"best_{m}": summary["mean_best"][m][t] for m in summary["mean_best"]}, step=t + 1)
    for f in ("emulate.json", "emulate/summary.json", "emulate/topk.md", "emulate/bo_curves.png", "emulate/snapshots"):
        run.log_artifact(reports / f)
    return summary
