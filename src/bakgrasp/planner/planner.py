"""The grasp planner: an observation and a task in, the paper's ranked grasps out — in the input's frame.

    planner = Planner.load()    # paths.model (data/model/model.pt); or a file, or an MLflow URI: runs:/<id>/model
    ranking = planner.rank("mug.obj", "pour", top=10)        # a mesh, a cloud, or a DepthObservation
    ranking.poses[0]                                         # 4 × 4 gripper pose in the file's frame

Pipeline (:mod:`.perception`): a mesh is used as it is (metres, z up); a cloud or a depth image is
segmented (table plane, largest cluster) and reconstructed as a closed height field over the table.  The
object frame is the mesh's bounding-box centre with the input's axes (the paper's footnote); its 50³ voxels
and the grasp space's robot grid (:meth:`~bakgrasp.schema.GraspSpace.robot`, 4,500 candidates) are scored by
the TOG-CNN in one call after each candidate was approached and closed on the mesh (kept: both pads touch,
the approach is not blocked, the gripper stays clear of the table).  The ranking is the paper's top-k
(:mod:`.ranking`): the ζ̂ > 0.5 pool by ξ̂2.  An object category is never needed.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh

from .. import catalog
from ..config import defaults, in_project
from ..errors import InputError, MissingInput
from ..grasp import Grasps
from ..io import file_sha
from ..model import load_model, model_space, pick_device
from ..schema import BOSettings, GraspSpace, GripperSpec, PerceptionSettings, PlannerSettings
from ..sim.world import world as sim_world
from .observation import CloudObservation, DepthFrame, DepthObservation, MeshObservation, Observation, as_observation
from .perception import Perception, PerceptionError, object_candidates, perceive_cloud, score, verify
from .poses import pose_stamped, pre_grasp
from .ranking import candidate_set, checked, first_choices, product_top

RANK_BY = {"xi1": 0, "xi2": 1, "xi3": 2}  # the paper's rule: the pool (ζ̂ > 0.5), then the highest ξ̂_i
BY = (*RANK_BY, "zeta_xi2")  # zeta_xi2: the checked candidates' highest ζ̂ · ξ̂2 (ranking.product_top)


@dataclass
class Ranking:
    """Ranked grasps of one observation and task.  ``grasps`` and ``poses`` [K, 4, 4] are in the input's
    frame (metres scaled back to its units); ``xi`` [K, 3], ``zeta`` [K] the CNN's scores; ``index`` [K]
    the candidates' rows in ``perception`` (object frame, metres), which keeps every candidate and the
    mesh and voxels it was scored on; ``frame`` maps the object frame to the input's."""

    task: str
    grasps: Grasps
    poses: np.ndarray
    xi: np.ndarray
    zeta: np.ndarray
    index: np.ndarray
    perception: Perception
    frame: np.ndarray
    seconds: dict[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.index)

    def records(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per grasp: rank, pose, point, normal, roll, standoff, xi1–xi3, zeta, candidate,
        checked (it passed the checks on the reconstruction)."""
        out = []
        for r, (g, T, xi, z, i) in enumerate(zip(self.grasps.records(), self.poses, self.xi, self.zeta, self.index)):
            out.append(
                {
                    "rank": r + 1,
                    "pose": np.round(T, 6).tolist(),
                    **_rounded(g),
                    "xi1": float(xi[0]),
                    "xi2": float(xi[1]),
                    "xi3": float(xi[2]),
                    "zeta": float(z),
                    "candidate": int(i),
                    "checked": bool(self.perception.keep[i]),
                }
            )
        return out

    def ros(self, frame_id: str, approach: float = 0.10) -> list[dict[str, Any]]:
        """Per grasp, in rank order: ``grasp`` and ``pre_grasp`` as geometry_msgs/PoseStamped fields in
        ``frame_id`` (the input's frame, position in metres; :mod:`.poses`), the pre-grasp ``approach``
        metres back along the approach axis, with rank, ξ̂, ζ̂ and whether it passed the checks."""
        scale = float(np.cbrt(np.linalg.det(self.frame[:3, :3])))  # input units per metre
        return [
            {
                "rank": r["rank"],
                "grasp": pose_stamped(T, frame_id, scale),
                "pre_grasp": pose_stamped(pre_grasp(T, approach, scale), frame_id, scale),
                **{k: r[k] for k in ("xi1", "xi2", "xi3", "zeta", "checked")},
            }
            for r, T in zip(self.records(), self.poses)
        ]

    def mesh(self) -> trimesh.Trimesh:
        """The (perceived) object mesh in the input's frame."""
        m = self.perception.mesh.copy()
        m.apply_transform(self.frame)
        return m


def _rounded(g: dict) -> dict:
    return {k: (np.round(v, 6).tolist() if isinstance(v, list) else round(v, 6)) for k, v in g.items()}


def resolve_model(model: str | Path) -> Path:
    """A local model file from a path or an MLflow URI — the train stage's logged model (``runs:/<id>/model``,
    ``models:/bakgrasp-togcnn/<version>``: its ``artifacts/model.pt``), or a file artifact — downloaded
    through MLflow's client."""
    s = str(model)
    if ":/" in s and not Path(s).exists():
        # lazy: MLflow takes ~2 s to import; only tracked runs need it
        import mlflow

        try:
            local = Path(mlflow.artifacts.download_artifacts(artifact_uri=s))
        except Exception as exc:  # noqa: BLE001 — unknown run, no such artifact, no server
            raise MissingInput(
                f"{s}: cannot fetch the model from MLflow ({type(exc).__name__}: {str(exc)[:160]})"
            ) from None
        if local.is_dir():
            return next(
                (p for p in (local / "artifacts" / "model.pt", local / "model.pt") if p.is_file()),
                local / "artifacts" / "model.pt",
            )
        return local
    return Path(s)


MODEL_ENV = "BAKGRASP_MODEL"


def default_model(model_path: str) -> str:
    """The model when none is named: ``$BAKGRASP_MODEL`` (a file or an MLflow URI), else — inside a bakgrasp
    project — its trained model (``paths.model``, ``model_path``, under the project's root, wherever in it
    the command runs); outside one there is no default."""
    env = os.environ.get(MODEL_ENV)
    if env:
        return env
    root = in_project()
    if root is None:
        raise MissingInput(
            f"no model given: pass --model FILE|URI (a trained model.pt, runs:/<id>/model, "
            f"models:/bakgrasp-togcnn/<version>) or set {MODEL_ENV}; only inside a bakgrasp project is its "
            "trained model the default"
        )
    p = Path(model_path)
    return str(p if p.is_absolute() else root / p)


class Planner:
    """A trained TOG-CNN with the perception and gripper it plans for (module docstring)."""

    def __init__(
        self,
        model,
        meta: dict,
        source: Path,
        perception: PerceptionSettings,
        gripper: GripperSpec,
        settings: PlannerSettings,
        bo: BOSettings,
        device: torch.device,
        uri: str | None = None,
    ):
        self.model, self.meta, self.source, self.bo = model, meta, source, bo
        # what finds the model again (a session remembers it): the MLflow URI it came from, else its file
        self.uri = uri or str(Path(source).resolve())
        self.space: GraspSpace = model_space(meta, source)
        self.perception, self.gripper, self.settings, self.device = perception, gripper, settings, device
        self.digest = file_sha(source)
        if model.cfg.resolution != perception.resolution:
            raise InputError(
                f"{source} takes {model.cfg.resolution}³ grids, perception.resolution={perception.resolution}"
            )

    @classmethod
    def load(cls, model: str | Path | None = None, overrides: list[str] | None = None) -> "Planner":
        """The planner of a model file or MLflow URI (default: :func:`default_model`), with the configuration's
        perception, gripper and planner settings — the project's ``conf/``, else the package's own —
        (``overrides``: Hydra-style ``key=value`` changes, e.g. ``planner.workspace=null``)."""
        cfg = defaults(list(overrides or []))
        device = pick_device(cfg.planner.device)
        given = str(default_model(cfg.paths.model) if model is None else model)
        path = resolve_model(given)
        net, meta = load_model(path, device)
        net.requires_grad_(False)
        perception = cfg.perception.replace(workspace=cfg.planner.workspace)
        uri = given if ":/" in given and not Path(given).exists() else None
        return cls(net, meta, path, perception, cfg.gripper, cfg.planner, cfg.bo, device, uri)

    # ------------------------------------------------------------------ perception

    def perceive(self, observation: Observation | str | Path, seed: int | None = None) -> tuple[Perception, np.ndarray]:
        """(the scene's candidates on the object's mesh in the object frame, the 4 × 4 object → input
        frame map).  Raises :class:`~bakgrasp.errors.InputError` naming the file when the observation
        cannot be read or shows no object."""
        obs = as_observation(observation)
        seed = self.settings.seed if seed is None else int(seed)
        st, spec, space = self.perception, self.gripper, self.space
        t0 = time.perf_counter()
        try:
            if isinstance(obs, MeshObservation):
                mesh = obs.load()
                per = object_candidates(
                    mesh,
                    np.zeros(len(mesh.faces), dtype=bool),
                    None,
                    st,
                    spec,
                    sim_world(),
                    seed,
                    space,
                    t1=t0,
                    screen_faces=self.settings.screen_faces,
                )
                scale = obs.scale
            elif isinstance(obs, CloudObservation):
                pts = obs.load()
                if not obs.table:  # the object alone: a horizontal support just below its lowest point
                    floor = float(pts[:, 2].min()) - 2.0 * st.plane_threshold
                    pts = np.concatenate([pts, _support(pts, floor, st.downsample)])
                per = perceive_cloud(
                    pts,
                    st,
                    spec,
                    sim_world(),
                    seed,
                    space,
                    None if obs.eye is None else np.asarray(obs.eye) * obs.scale,
                    t0=t0,
                )
                scale = obs.scale
            elif isinstance(obs, (DepthObservation, DepthFrame)):
                pts, eye = obs.load()
                per = perceive_cloud(pts, st, spec, sim_world(), seed, space, eye, t0=t0)
                scale = 1.0
            else:  # as_observation returns one of the three
                raise InputError(f"not an observation: {obs!r}")
        except PerceptionError as exc:
            raise InputError(f"{_name(obs)}: {exc}") from None
        F = np.eye(4)
        F[:3, :3] /= scale
        F[:3, 3] = per.origin / scale
        return per, F

    # ------------------------------------------------------------------ ranking

    def check_task(self, task: str) -> int:
        if task not in catalog.TASK_INDEX:
            raise InputError(f"task={task!r}: the network knows {', '.join(catalog.TASKS)}")
        return catalog.TASK_INDEX[task]

    def rank(
        self,
        observation: Observation | str | Path,
        task: str,
        top: int | None = None,
        by: str | None = None,
        seed: int | None = None,
        unchecked: bool = False,
    ) -> Ranking:
        """The top-``top`` grasps (module docstring) for ``task``; ``by`` (default ``planner.rank_by``) xi1 |
        xi2 | xi3 (the paper's rule by that score) | zeta_xi2 (:func:`~.ranking.product_top`).  When no
        candidate passes the checks on the reconstruction it raises (:func:`require_checked`), unless
        ``unchecked``: then the pool's fallback is ranked, each record's ``checked`` False."""
        self.check_task(task)
        by = self.settings.rank_by if by is None else by
        if by not in BY:
            raise InputError(f"by={by!r}: rank by one of {', '.join(BY)}")
        top = self.settings.top if top is None else int(top)
        if top <= 0:
            raise InputError(f"top={top}: must be positive")
        per, F = self.perceive(observation, seed)
        if not unchecked:
            require_checked(per, _name(as_observation(observation)))
        score(per, self.model, task, self.space, self.device)
        if len(self.pool(per)) == 0:
            raise InputError(
                f"{_name(as_observation(observation))}: no candidate grasp passes the checks on the "
                "reconstruction (every approach collides or misses)"
            )
        ranked = self.top(per, F, task, top, by=by)
        if not unchecked:  # a screened mesh's candidates may all fail on the mesh itself
            require_checked(per, _name(as_observation(observation)))
        return ranked

    def pool(self, per: Perception) -> np.ndarray:
        """The candidates the ranking and BO choose from (:func:`~.ranking.candidate_set`)."""
        return candidate_set(per.keep, per.clear, per.zeta, self.settings.min_candidates)

    def top(self, per: Perception, F: np.ndarray, task: str, k: int, accept=None, by: str = "xi2") -> Ranking:
        """The top ``k`` of a scored perception's pool by ``by``; with ``accept(i)`` (the robot's check of
        candidate i) the accepted ones, topped up with the best rejected when fewer than ``k`` pass.  Candidates
        of a screened mesh are verified on the mesh itself (:func:`~.perception.verify`) and the choice made
        again until every one chosen is exact."""
        while True:
            if by == "zeta_xi2":
                idx = product_top(per.xi, per.zeta, checked(per.keep, per.clear), k, accept)
            else:
                idx = first_choices(per.xi, self.pool(per), k, accept, RANK_BY[by])
            if per.exact is None or per.exact[idx].all():
                return self.ranking(per, F, task, idx)
            verify(per, idx, sim_world(), self.gripper, self.perception)

    def ranking(self, per: Perception, F: np.ndarray, task: str, idx: np.ndarray) -> Ranking:
        """Rows ``idx`` of a scored perception as a :class:`Ranking` in the input's frame."""
        g = Grasps.from_array(per.candidates[idx])
        return Ranking(
            task=task,
            grasps=g.transformed(F),
            poses=poses_in(F, g, per.palm_offset[idx]),
            xi=per.xi[idx],
            zeta=per.zeta[idx],
            index=np.asarray(idx, dtype=np.int64),
            perception=per,
            frame=F,
            seconds=dict(per.seconds),
        )


def require_checked(per: Perception, name: str) -> None:
    """Refuse a perception none of whose candidates passes the checks (both pads on the object, the approach
    clear, the gripper clear of the table): ranking the misses would hand a robot grasps known to fail."""
    if not per.keep.any():
        raise InputError(
            f"{name}: none of the {len(per.keep):,} candidate grasps passes the checks on the "
            "reconstruction (flat, tiny or huge for the gripper? check the units); "
            "--unchecked ranks them anyway, marked"
        )


def poses_in(F: np.ndarray, g: Grasps, palm_offset: np.ndarray) -> np.ndarray:
    """Gripper poses [N, 4, 4] of object-frame grasps at their palm offsets, in the frame the similarity F
    maps to (lengths, palm offsets included, in that frame's units)."""
    return g.transformed(F).poses(np.asarray(palm_offset, np.float64) * np.cbrt(np.linalg.det(F[:3, :3])))


def _support(pts: np.ndarray, z: float, step: float) -> np.ndarray:
    """A horizontal patch of points at height z under a cloud's footprint (+ a margin): its table."""
    lo, hi = pts[:, :2].min(0) - 0.05, pts[:, :2].max(0) + 0.05
    xs, ys = np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)


def _name(obs) -> str:
    return str(getattr(obs, "path", None) or getattr(obs, "depth", obs))
