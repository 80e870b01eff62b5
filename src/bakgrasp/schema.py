"""Typed schemas of every configuration section: the one way configuration reaches code.

``conf/`` holds every default; these models hold none.  :func:`bakgrasp.config.settings` validates a whole
composition (``params.yaml`` or a Hydra composition) against :class:`Config` before a stage does any work:
types and ranges are checked, enums name what is allowed, unknown keys are refused in every section
(``+sim.nonexistent=1`` included), and every error names the full key and the value.  Library code takes
the typed sections (``cfg.train``, ``cfg.gripper`` …), never a raw mapping.

The models are pydantic v2 (``extra="forbid"``, frozen); lists become tuples.  What a section
means is computed where that meaning lives: the grasp grid of a :class:`GraspSpace` by
:func:`bakgrasp.grasp.grid`, the gripper's URDF and pad geometry of a :class:`GripperSpec` by
:mod:`bakgrasp.sim.gripper`; a section keeps only properties derived from its own values.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from . import catalog, paper
from .settings import Section

# ------------------------------------------------------------------ value types

PosInt = Annotated[int, Field(gt=0)]
NonNegInt = Annotated[int, Field(ge=0)]
PosFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
Seed = Annotated[int, Field(ge=0, lt=2**32)]
MAX_TRIALS = 1000  # BO trials of one run: the engine allocates members × trials × d up front
Trials = Annotated[int, Field(gt=0, le=MAX_TRIALS)]
Channels = Annotated[int, Field(gt=0, le=512)]
Width = Annotated[int, Field(gt=0, le=4096)]  # a layer's width: a model file's config is bounded before it is built
CropSide = Annotated[int, Field(gt=0, le=16)]  # ≤ 16³ crop samples per grasp
CropSpan = Annotated[float, Field(gt=0, le=128)]
Device = Annotated[str, AfterValidator(lambda v: _device(v))]

# names the configuration may use (light constants: the heavy modules import them from here)
BO_METHODS = ("random", "se", "phi", "sum", "bak", "pibo", "bak_pibo")
GP_METHODS = ("se", "phi", "sum", "bak", "pibo", "bak_pibo")
PRIOR_METHODS = ("pibo", "bak_pibo")  # πBO: the acquisition times the prior π(x)^(β/n) (bakgrasp.bo.prior)
BENCHMARKS = ("ackley2d", "ackley2d_far", "ackley10d", "rastrigin10d", "branin_fid50", "branin_fid0")
PHI_VARIANTS = ("exact", "noisy", "biased", "misleading")
EMULATE_METHODS = ("se", "phi", "sum", "bak", "random")

BOMethod = Literal["random", "se", "phi", "sum", "bak", "pibo", "bak_pibo"]
Benchmark = Literal["ackley2d", "ackley2d_far", "ackley10d", "rastrigin10d", "branin_fid50", "branin_fid0"]
PhiVariant = Literal["exact", "noisy", "biased", "misleading"]
Category = Annotated[str, AfterValidator(lambda v: _one_of(v, catalog.CATEGORY_NAMES, "a catalog category"))]


def _one_of(v: str, allowed: tuple[str, ...], what: str) -> str:
    if v not in allowed:
        raise ValueError(f"{v!r} is not {what} (allowed: {', '.join(allowed)})")
    return v


def _device(v: str) -> str:
    if v in ("auto", "cpu") or v == "cuda" or v.startswith("cuda:"):
        return v
    raise ValueError(f"{v!r} is not a device (allowed: auto, cpu, cuda, cuda:<index>)")


def _trials_hold_init(section):
    """The first ``n_init`` trials (random or the CNN's choices) fit in ``trials``."""
    if section.n_init > section.trials:
        raise ValueError(f"n_init={section.n_init} exceeds trials={section.trials}")
    return section


def _range(lo_hi: tuple[float, float], key: str) -> tuple[float, float]:
    if lo_hi[0] > lo_hi[1]:
        raise ValueError(f"{key}: [min, max] with min > max: {list(lo_hi)}")
    return lo_hi


Range = tuple[float, float]


# ------------------------------------------------------------------ small sections


class GraspSpace(Section):
    """The grasp grid, the robot's grid, the ranges BO searches and the feature scaling (``conf/grasp/``);
    stored with every trained model (``meta["grasp"]``)."""

    points: Annotated[int, Field(gt=0)]  # surface points per object
    rolls: Annotated[tuple[float, ...], Field(min_length=1)]  # ψ of the grid (rad)
    standoffs: Annotated[tuple[Annotated[float, Field(ge=0)], ...], Field(min_length=1)]  # d of the training grid (m)
    d_scale: Annotated[float, Field(gt=0)]  # network feature d·d_scale
    robot_standoffs: Annotated[tuple[Annotated[float, Field(ge=0)], ...], Field(min_length=1)]  # the robot's d (m)

    @property
    def per_point(self) -> int:
        return len(self.rolls) * len(self.standoffs)

    @property
    def grasps_per_object(self) -> int:
        return self.points * self.per_point

    @property
    def max_standoff(self) -> float:
        """The largest standoff the network was trained on (a robot's table stop may grow d up to it)."""
        return float(max(self.standoffs))

    @property
    def roll_range(self) -> tuple[float, float]:
        """BO's continuous ψ: the grid's [min, max] (the CNN's ξ̂ is informed only there)."""
        return float(min(self.rolls)), float(max(self.rolls))

    @property
    def standoff_range(self) -> tuple[float, float]:
        """BO's continuous d: the robot grid's [min, max]."""
        return float(min(self.robot_standoffs)), float(max(self.robot_standoffs))

    def robot(self) -> "GraspSpace":
        """The space of the robot's candidates: the grid with the robot's standoffs."""
        return self.replace(standoffs=self.robot_standoffs)


class GripperSpec(Section):
    """The gripper's geometry and drive (``conf/gripper/``), and the geometry derived from it."""

    name: str
    opening: PosFloat  # m between the inner pad faces when fully open
    stroke: PosFloat  # m per finger
    finger_length: PosFloat  # along z
    finger_width: PosFloat  # along x
    finger_thickness: PosFloat  # along y
    palm_depth: PosFloat  # along z (behind z = 0)
    palm_width: PosFloat  # along y
    palm_height: PosFloat  # along x
    palm_mass: PosFloat
    finger_mass: PosFloat
    max_force: PosFloat  # N per finger
    max_velocity: PosFloat  # m/s
    friction: Annotated[float, Field(ge=0)]  # rigid plastic

    @model_validator(mode="after")
    def _stroke(self) -> "GripperSpec":
        if self.stroke * 2 > self.opening + 1e-9:
            raise ValueError(f"gripper.stroke={self.stroke} must be at most half of gripper.opening={self.opening}")
        return self


class Paths(Section):
    data: str
    reports: str
    model: str  # the trained network's file (train writes it beside its checkpoints)


class Profile(Section):
    """The profile group's sizes (read only through interpolations in the other sections)."""

    name: str
    objects_per_category: PosInt
    objects_total: Optional[PosInt]
    bo_runs: PosInt
    bo_trials: Trials
    bo_engine: Engine  # bo.engine
    phi_study_runs: PosInt
    train_epochs: PosInt
    train_grasps: PosInt
    train_patience: PosInt
    train_repeats: PosInt
    emulate_pairs: Union[Literal["all"], tuple[str, ...]]
    emulate_runs: PosInt
    fidelity_candidates: PosInt  # the agreement ladder's candidates per unit
    emulate_dev_seeds: tuple[int, ...]
    emulate_report_seeds: tuple[int, ...]


class _ObjectsBase(Section):
    categories: Union[Literal["all"], tuple[Category, ...]]
    seed: Seed
    max_faces: PosInt
    max_file_mb: PosFloat
    max_failed_fraction: Fraction  # ingest fails when more of the inputs than this are skipped

    @model_validator(mode="after")
    def _some_categories(self):
        if self.categories != "all" and not self.categories:
            raise ValueError("objects.categories is empty (use all or a list of catalog categories)")
        return self


class ProceduralObjects(_ObjectsBase):
    source: Literal["procedural"]
    per_category: PosInt
    total: Optional[PosInt]
    scale: Literal["category"]


class _ImportedObjects(_ObjectsBase):
    root: Optional[str]  # required by ingest (the error says how to set it); null in conf/
    per_category: Optional[PosInt]
    total: Optional[PosInt]
    scale: Literal["category", "source"]
    units: Literal["m", "cm", "mm"]
    size_tolerance: Annotated[float, Field(ge=1)]


class FilesObjects(_ImportedObjects):
    source: Literal["files"]
    extensions: tuple[Annotated[str, Field(strict=True, min_length=1)], ...]
    category_map: dict[str, Category]


class ShapeNetObjects(_ImportedObjects):
    source: Literal["shapenet"]
    synsets: dict[str, Category]


Objects = Annotated[Union[ProceduralObjects, FilesObjects, ShapeNetObjects], Field(discriminator="source")]


class Voxel(Section):
    resolution: Annotated[int, Field(ge=8, le=256)]
    padding: NonNegInt

    @model_validator(mode="after")
    def _room(self):
        if 2 * self.padding >= self.resolution - 2:
            raise ValueError(f"voxel.padding={self.padding} leaves no room in a {self.resolution}³ grid")
        return self


class Gallery(Section):
    per_category: PosInt
    max_objects: PosInt


class Ingest(Section):
    gallery: Gallery


class SimFigures(Section):
    objects: NonNegInt


class SimSettings(Section):
    """The kinematic closing and labelling of the grasp grid (``conf/sim/``; the grid: ``conf/grasp/``)."""

    seed: Seed
    pad_grid: tuple[PosInt, PosInt]
    block_tol: NonNegFloat
    patch_tol: NonNegFloat
    label_samples: PosInt
    max_failed_fraction: Fraction  # simulate fails when more objects than this fail
    figures: SimFigures


def _holdout_variants(v: dict) -> dict:
    for cat, var in v.items():
        if cat not in catalog.VARIANTS:
            raise ValueError(f"shard.holdout_variants.{cat}: not a category (known: {', '.join(catalog.VARIANTS)})")
        if var not in catalog.VARIANTS[cat]:
            raise ValueError(
                f"shard.holdout_variants.{cat}={var!r}: not one of its variants ({', '.join(catalog.VARIANTS[cat])})"
            )
    return v


class Shard(Section):
    fractions: tuple[Fraction, Fraction, Fraction]
    seed: Seed
    split: Literal["objects", "variants", "categories"]  # the protocol: what the test set holds
    holdout_variants: Annotated[dict[str, str], AfterValidator(_holdout_variants)]
    holdout_categories: tuple[Category, ...]

    @model_validator(mode="after")
    def _sum(self):
        if abs(sum(self.fractions) - 1.0) > 1e-6 or self.fractions[0] <= 0:
            raise ValueError(
                f"shard.fractions={list(self.fractions)}: train/val/test fractions must sum to 1 "
                "with a non-empty train share"
            )
        return self


class ModelConfig(Section):
    """The TOG-CNN's architecture (``conf/model/``; stored with every trained model)."""

    channels: tuple[Channels, Channels, Channels, Channels]
    global_dim: Width
    grasp_dim: Width
    hidden: Width
    task_hidden: Width
    dropout: Annotated[float, Field(ge=0, lt=1)]
    resolution: Annotated[int, Field(ge=8, le=128)]
    # the gripper-frame occupancy crop (docs/model.md): its code width (0: no crop, the network before it),
    # its lattice (pad width, closing, approach axis) and the lattice's extent along each, in voxels
    crop_dim: Annotated[int, Field(ge=0, le=4096)]
    crop: tuple[CropSide, CropSide, CropSide]
    crop_span: tuple[CropSpan, CropSpan, CropSpan]


class TrainSettings(Section):
    epochs: PosInt
    batch_objects: PosInt
    grasps_per_object: PosInt
    repeats: PosInt  # passes over the training objects per epoch (fresh grasps and rotations each)
    val_grasps: PosInt
    lr: PosFloat
    weight_decay: NonNegFloat
    patience: PosInt
    rotation: Literal["vertical", "so3", "none"]
    xi_weight: NonNegFloat
    zeta_weight: NonNegFloat
    seed: Seed
    device: Device
    precision: Literal["auto", "fp32", "bf16"]  # auto: bf16 autocast on CUDA and on CPUs with bf16 instructions
    threads: NonNegInt  # torch CPU threads (0: torch's default)


class Evaluate(Section):
    split: Literal["train", "val", "test"]
    precision_at: PosInt
    figure_objects: NonNegInt
    device: Device
    bootstrap: Annotated[int, Field(ge=100)]  # resamples of the test objects for the 95 % intervals
    seed: Seed
    views: Literal["full", "perceived"]  # the test objects' full meshes, or one noisy depth view of each


class Bench(Section):
    names: Annotated[tuple[Benchmark, ...], Field(min_length=1)]


# ------------------------------------------------------------------ BO


# bo.engine → (how the GP is fitted, how the acquisition is maximised) every trial: Adam steps (the shortcut),
# BoTorch's L-BFGS-B (fit_gpytorch_mll / gen_candidates_scipy), or the same L-BFGS-B fused over the members,
# the converged ones dropping out (bakgrasp.bo.fused)
ENGINES = {
    "fast": ("adam", "adam"),
    "lbfgs_fit": ("lbfgs", "adam"),
    "lbfgs": ("lbfgs", "lbfgs"),
    "converged": ("converged", "converged"),
}
Engine = Literal["fast", "lbfgs_fit", "lbfgs", "converged"]


class Fit(Section):
    """Marginal-likelihood refit every trial, warm-started (``steps``: the fast engine's Adam steps)."""

    steps_first: PosInt
    steps: NonNegInt
    lr: PosFloat


class AcqOpt(Section):
    """Acquisition maximisation per member: random points (or, on a candidate domain with ``grid`` > 0,
    every candidate × a grid of ``grid`` values per continuous dimension), the best ``restarts`` refined as
    ``bo.engine`` says (``steps``, ``lr``: the fast engine's Adam)."""

    raw_samples: PosInt
    grid: NonNegInt
    restarts: PosInt
    steps: NonNegInt
    lr: PosFloat


class PriorSettings(Section):
    """πBO (Hvarfner et al. 2022): log α(x) + (β/n) log π(x), log π = κ (F(s(x)) − 1), F the rank of the
    prior score s among ``reference`` points; n the BO iteration (1 after the initial design)."""

    beta: NonNegFloat  # 0: trials / 10 (the paper's choice)
    kappa: NonNegFloat  # π's sharpness: the best-ranked point is e^κ times as likely as the worst
    reference: PosInt  # random reference points for F on a continuous domain (a candidate domain uses its grid)


class BOSettings(Section):
    """What the batched BO engine needs (:class:`bakgrasp.bo.engine.BatchedBO`)."""

    trials: Trials
    n_init: PosInt
    acquisition: Literal["logei", "ucb"]
    ucb_beta: NonNegFloat
    p: Fraction  # BAK: P(k_SE) at each trial (eq. 2)
    engine: Engine  # ENGINES: the fit and the acquisition's refinement
    fit: Fit
    acq_opt: AcqOpt
    prior: PriorSettings
    ties: Literal["uninformative", "standardize"]  # a member whose observations are all equal (module bo.engine)
    lengthscale: Optional[Union[PosFloat, tuple[PosFloat, ...]]]  # k_SE prior median; null: BoTorch's prior
    phi_lengthscale: Optional[PosFloat]  # k_φ's; null: ``lengthscale`` when one number, else BoTorch's

    @model_validator(mode="after")
    def _init(self):
        return _trials_hold_init(self)

    @property
    def fit_method(self) -> str:
        return ENGINES[self.engine][0]

    @property
    def acq_method(self) -> str:
        return ENGINES[self.engine][1]

    @classmethod
    def of(cls, other: "BOSettings", **changes: Any) -> "BOSettings":
        """The engine's settings of ``other`` (a bo section, say) with ``changes``, validated."""
        return cls.model_validate({**{k: getattr(other, k) for k in cls.model_fields}, **changes})


class PhiStudy(Section):
    enabled: bool
    benchmarks: tuple[Benchmark, ...]
    variants: tuple[PhiVariant, ...]
    methods: tuple[BOMethod, ...]
    runs: PosInt
    trials: Trials
    noise: NonNegFloat
    shift: NonNegFloat


class BOConfig(BOSettings):
    method: Union[Literal["all"], BOMethod]
    methods: Annotated[tuple[BOMethod, ...], Field(min_length=1)]
    runs: PosInt
    seed: Seed
    phi_study: PhiStudy


# ------------------------------------------------------------------ emulate


class Truth(Section):
    """Hidden physical truth per EOD object (the sim-to-real dials)."""

    friction: Annotated[Range, AfterValidator(lambda r: _range(r, "emulate.truth.friction"))]
    mass_scale: PosFloat
    com_shift: Annotated[Range, AfterValidator(lambda r: _range(r, "emulate.truth.com_shift"))]


class Intrinsics(Section):
    width: PosInt
    height: PosInt
    fx: PosFloat
    fy: PosFloat
    cx: float
    cy: float

    @property
    def K(self):
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


class CameraSettings(Section):
    """A Kinect-like depth camera (:mod:`bakgrasp.sim.camera`)."""

    intrinsics: Intrinsics
    eye: tuple[float, float, float]  # world position (m)
    target: tuple[float, float, float]  # looked-at point
    near: PosFloat
    far: PosFloat
    noise_scale: NonNegFloat  # multiplies σ_z (0 = exact depth)
    quantization: NonNegFloat  # q in Δz = q·z² (0 = none)
    grazing: Annotated[float, Field(gt=0, le=90)]  # degrees
    dropout: Fraction


class CellSettings(Section):
    """The emulated robot cell (:mod:`bakgrasp.emulate.cell`)."""

    arm_urdf: str
    arm_base: tuple[float, float, float]
    arm_home: Annotated[tuple[float, ...], Field(min_length=1)]
    mount: NonNegFloat  # flange → palm front along the flange axis (m): adapter + palm depth
    table_size: tuple[PosFloat, PosFloat]
    table_friction: NonNegFloat
    pregrasp: NonNegFloat
    lift: PosFloat
    rise: PosFloat  # m the object must rise to count as lifted at all
    approach_steps: PosInt
    lift_steps: PosInt
    ik_tol: PosFloat
    ik_angle_tol: PosFloat  # degrees
    ik_restarts: NonNegInt
    finger_friction: NonNegFloat  # μ_0: Bullet multiplies it with the object's μ
    pad_patch_radius: NonNegFloat  # m: each pad's contact patch, a disc; it resists torsion up to (2/3) μ a N
    standoff_slip: Fraction  # finger friction × (1 − slip·d/d_max), d_max the grasp space's max standoff
    constraint_force: PosFloat
    dt: PosFloat
    approach_s: PosFloat
    guard: bool  # the approach stops where the gripper first touches the object or the table (a guarded move)
    coupled_fingers: bool  # the two fingers move as one (q_1 = q_0), as one servo drives a parallel gripper's
    close_s: PosFloat
    lift_s: PosFloat
    hold_s: PosFloat
    decomposition: Literal["coacd", "vhacd"]  # the true object's convex contact shapes (emulate.decompose)
    coacd_threshold: PosFloat  # CoACD's concavity bound (decomposition: coacd)
    vhacd_resolution: PosInt  # V-HACD's voxels (decomposition: vhacd)


class PerceptionSettings(Section):
    """Depth image / point cloud → object mesh → candidates (:mod:`bakgrasp.planner.perception`)."""

    workspace: Optional[tuple[Range, Range, Range]]  # world box the object is looked for in; None: everywhere
    downsample: PosFloat
    plane_threshold: PosFloat
    plane_iterations: PosInt
    min_plane_normal_z: Fraction
    above_plane: NonNegFloat  # points nearer the plane than this are table
    cluster_eps: PosFloat
    cluster_min_points: PosInt
    cells: PosInt
    cell_min: PosFloat
    cell_max: PosFloat
    table_margin: NonNegFloat  # clearance a candidate's gripper keeps from the table plane
    table_stop: bool  # a downward approach that would reach into the table stops above it (the standoff grows)
    table_stop_min_up: Fraction  # ... when the approach axis points at least this much down (cos of the angle)
    require_grasp: bool  # keep only candidates whose closing on the reconstruction touches with both pads
    min_pad_hits: PosInt  # of the pad rays per finger
    carve: bool  # holes of the height field are capped by the camera's lines of sight
    max_faces: PosInt  # quadric decimation of the height field (the kinematic approach's cost)
    resolution: Annotated[int, Field(ge=8, le=256)]
    padding: NonNegInt


class Lengthscales(Section):
    """k_SE lengthscale prior medians in physical units (turned into unit-cube ones per pair)."""

    point: PosFloat  # m
    normal: PosFloat  # unit-vector component
    roll: PosFloat  # rad
    standoff: PosFloat  # m


class ExperimentSettings(Section):
    """Top-10 and BO on each pair (:mod:`bakgrasp.emulate.experiments`)."""

    topk: PosInt
    min_candidates: PosInt
    trials: Trials
    n_init: PosInt
    runs: PosInt
    methods: Annotated[tuple[BOMethod, ...], Field(min_length=1)]
    plan_filter: bool  # top-10 and the first BO trials skip what the planner rejects; BO's proposals move
    plan_checks: PosInt  # to the nearest plannable grasp (at most this many plans per proposal)
    reject_infeasible: bool  # BO proposals failing the candidates' checks are not executed (score 0)

    @model_validator(mode="after")
    def _init(self):
        return _trials_hold_init(self)


class SessionSettings(Section):
    """An ask/tell grasp session (:class:`bakgrasp.planner.session.GraspSession`)."""

    method: BOMethod
    trials: Trials
    n_init: PosInt
    # the GP's lengthscale priors, for sessions and for the emulated experiments alike (one place)
    lengthscale: PosFloat  # prior median (unit cube, both kernels)
    lengthscales: Optional[Lengthscales]  # k_SE's in physical units instead of ``lengthscale``; null: none
    phi_lengthscale: Optional[PosFloat]  # k_φ's (ξ̂ units); null: ``lengthscale``
    repair_checks: PosInt  # a rejected proposal moves to the nearest accepted grasp: at most this many checks
    # none accepted within them: raise NoAcceptedGrasp | search every alternative, nearest first, then raise |
    # keep the proposal, flagged accepted=False (the emulated cell's protocol: its executor scores it)
    unaccepted: Literal["raise", "search", "keep"]

    @model_validator(mode="after")
    def _init(self):
        return _trials_hold_init(self)


class PlannerSettings(Section):
    """The grasp planner (:class:`bakgrasp.planner.Planner`; ``conf/planner/``)."""

    device: Device
    top: PosInt
    rank_by: Literal["xi1", "xi2", "xi3", "zeta_xi2"]  # score/plan's order (the experiments keep the paper's xi2)
    min_candidates: PosInt
    workspace: Optional[tuple[Range, Range, Range]]
    screen_faces: Optional[PosInt]  # a mesh input with more faces is screened on a decimated copy (None: never)
    seed: Seed
    session: SessionSettings


def _pairs(v):
    catalog.parse_pairs(v)  # raises naming the pair
    return v


class Replacement(Section):
    """Between executions the object is put back with a seeded planar perturbation (emulate.study)."""

    xy: NonNegFloat  # m: σ of dx and dy (clipped at 2σ)
    yaw: NonNegFloat  # degrees: σ of the turn about the vertical (clipped at 2σ)


class Primary(Section):
    """The study's one primary hypothesis (declared before the run it judges; the other comparisons are
    secondary and Holm-adjusted): ``method`` against ``versus`` on per-unit success within the trials, by
    the pair-level sign-flip test (:func:`bakgrasp.emulate.clustered.primary_test`)."""

    method: BOMethod
    versus: Literal["topk", "random"]
    alternative: Literal["greater", "two-sided"]  # greater: method better
    alpha: Annotated[float, Field(gt=0, lt=1)]
    delta: PosFloat  # the difference in success the design is sized to detect (by simulation on dev draws)
    power: Annotated[float, Field(gt=0, lt=1)]
    report_seeds_from: int  # the rerun's report draws: this seed and the next ones, as many as the sizing gives
    sizing_draws: PosInt  # the first this many dev seeds size the rerun (bakgrasp.pipeline.emulate_sizing)


class Study(Section):
    """Pre-registered draws (bakgrasp.emulate.study): choices on dev seeds, results on report seeds."""

    dev_seeds: Annotated[tuple[int, ...], Field(min_length=1)]
    report_seeds: Annotated[tuple[int, ...], Field(min_length=1)]
    seeds: Literal["dev", "report"]  # which list this run draws its scenes from
    eod: Literal["paper", "heldout"]  # the EOD objects' variants: the paper's, or shard.holdout_variants
    placement: Replacement
    primary: Primary

    @model_validator(mode="after")
    def _disjoint(self):
        both = set(self.dev_seeds) & set(self.report_seeds)
        if both:
            raise ValueError(f"emulate.study: dev_seeds and report_seeds share {sorted(both)}: they must be disjoint")
        return self

    @property
    def draws(self) -> tuple[int, ...]:
        return self.dev_seeds if self.seeds == "dev" else self.report_seeds


MapKey = Literal["truth.friction", "truth.com_shift", "truth.mass_scale", "camera.noise_scale"]


class MapAxis(Section):
    key: MapKey  # a hidden-truth dial under emulate.
    levels: Annotated[tuple[Union[float, tuple[float, float]], ...], Field(min_length=2)]


class MapSlice(Section):
    x: MapAxis
    y: MapAxis


class Sensitivity(Section):
    """The cell's sensitivity map: declared before it is run."""

    draws: PosInt  # the first this many report seeds per cell
    runs: PosInt
    methods: Annotated[tuple[BOMethod, ...], Field(min_length=1)]
    slices: Annotated[tuple[MapSlice, ...], Field(min_length=1)]


class Fidelity(Section):
    """The agreement ladder (:mod:`bakgrasp.emulate.ladder`): declared before it is run, dev draws only."""

    draws: PosInt  # the first this many dev seeds
    candidates: PosInt  # per unit (draw x pair), the same number from every rank bin of the pool
    bins: PosInt  # rank bins (deciles: 10)


CalibrationKey = Literal[
    "truth.friction",
    "truth.mass_scale",
    "truth.com_shift",
    "camera.noise_scale",
    "cell.standoff_slip",
    "cell.pad_patch_radius",
    "cell.finger_friction",
]


class CalibrationDial(Section):
    key: CalibrationKey  # a sim-to-real dial under emulate.
    levels: Annotated[tuple[Union[float, tuple[float, float]], ...], Field(min_length=1)]


class Calibration(Section):
    """The cell calibrated against the paper's Table 3 (:mod:`bakgrasp.emulate.calibration`): declared
    before any calibration run; the fit reads the fit pairs only, dev draws only."""

    fit_pairs: Annotated[tuple[str, ...], Field(min_length=1)]
    check_pairs: Annotated[tuple[str, ...], Field(min_length=1)]
    draws: PosInt  # the first this many dev seeds, per pair (fit and check)
    eod: Literal["paper", "heldout"]  # the EOD variants the calibration runs on
    dials: Annotated[tuple[CalibrationDial, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _split(self):
        fit, check = set(self.fit_pairs), set(self.check_pairs)
        if fit & check:
            raise ValueError(f"emulate.calibration: fit_pairs and check_pairs share {sorted(fit & check)}")
        if fit | check != set(paper.TABLE3):
            missing, extra = sorted(set(paper.TABLE3) - fit - check), sorted((fit | check) - set(paper.TABLE3))
            raise ValueError(
                f"emulate.calibration: the split must cover Table 3's 15 pairs (missing {missing}, not in it {extra})"
            )
        keys = [d.key for d in self.dials]
        if len(set(keys)) != len(keys):
            raise ValueError(f"emulate.calibration.dials: a key twice in {keys}")
        return self


class Emulate(Section):
    pairs: Annotated[Union[Literal["all"], tuple[str, ...]], AfterValidator(_pairs)]
    snapshots: NonNegInt
    device: Device
    truth: Truth
    camera: CameraSettings
    cell: CellSettings
    experiments: ExperimentSettings
    study: Study
    sensitivity: Sensitivity
    fidelity: Fidelity
    calibration: Calibration


# ------------------------------------------------------------------ infrastructure


class LocalExecutor(Section):
    name: Literal["local"]
    workers: Optional[PosInt]  # null = all cores; 1 = run inline
    recycle: Optional[PosInt]  # a worker process is replaced after this many units (null: never)


class RayExecutor(Section):
    name: Literal["ray"]
    address: Optional[str]  # a running cluster; null: $RAY_ADDRESS, else a local Ray on 127.0.0.1
    workers: Optional[PosInt]


Executor = Annotated[Union[LocalExecutor, RayExecutor], Field(discriminator="name")]


class Tracking(Section):
    enabled: bool
    uri: Optional[str]  # null = sqlite:///<repo>/mlflow.db; $MLFLOW_TRACKING_URI wins over both
    experiment_prefix: Annotated[str, Field(min_length=1)]
    register_model: Optional[Annotated[str, Field(min_length=1)]]  # the train stage's registered model name
    best_metric: Annotated[str, Field(min_length=1)]  # a sweep's parent run names its best job by this metric
    best_mode: Literal["max", "min"]


class Config(Section):
    """The whole composition of ``conf/`` (what ``params.yaml`` holds)."""

    seed: Seed
    paths: Paths
    profile: Profile
    objects: Objects
    voxel: Voxel
    ingest: Ingest
    grasp: GraspSpace
    gripper: GripperSpec
    sim: SimSettings
    shard: Shard
    model: ModelConfig
    train: TrainSettings
    evaluate: Evaluate
    bench: Bench
    bo: BOConfig
    perception: PerceptionSettings
    planner: PlannerSettings
    emulate: Emulate
    executor: Executor
    tracking: Tracking

    def section(self, dotted: str) -> Any:
        """The value at a dotted key (``"bo.fit.lr"``)."""
        node: Any = self
        for part in dotted.split("."):
            node = getattr(node, part)
        return node


__all__ = [n for n in dir() if n[0].isupper()]
_ = (BaseModel, ConfigDict)  # re-exported for callers that build sections by hand
