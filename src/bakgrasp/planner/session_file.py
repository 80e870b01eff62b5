"""A grasp session's file as untrusted input: size-capped, checked against its schema before any array is
decoded, sealed with a digest, and its parts checked against each other.

A session file (:mod:`.session`) is JSON written by bakgrasp, but it may be edited, damaged or crafted.
:func:`check_document` reads it in this order, and every refusal is a :class:`~bakgrasp.errors.BadData`
naming the file and what is wrong (the CLI prints one line and exits 2):

1. the file's size (at most :data:`MAX_FILE_BYTES`) before it is parsed;
2. the document's schema (:class:`SessionDoc`): every key, type and range, finite numbers, at most
   :data:`MAX_MEMBERS` members, trials within the schema's bound;
3. its digest: the SHA-256 of the document without ``digest`` (:func:`seal`), so a hand edit (a score
   changed, a task renamed) is refused instead of rewritten;
4. every packed array's header (:func:`unpack`: one ``a.npy`` member, its dtype kind and shape within the
   bounds the planner implies) before its data is decompressed;
5. the parts against each other: the trials' scores equal the engine's data, indices lie in range, the
   pending proposals match the engine's, the grasp space and voxel grid match the planner's.

The digest is a seal against accidents, not a signature: a crafted file can carry a valid one, and then
steps 2, 4 and 5 bound what it can make bakgrasp do.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .. import catalog
from ..errors import BadData
from ..grasp import SearchBox
from ..io import read_json
from ..schema import BO_METHODS, MAX_TRIALS, Seed, SessionSettings

MAX_FILE_BYTES = 64 << 20  # a session of a 200k-face mesh is ~10 MB
MAX_MEMBERS = 256  # runs × methods of one emulated pair
MAX_MESH_VERTICES = 400_000  # the planner's mesh bound (perception.max_mesh_faces ≤ 200k faces)
MAX_MESH_FACES = 400_000
MAX_GP_VALUES = 1_000_000
GRASP_DIM = 8
UNIT_DIM = SearchBox.SURFACE + SearchBox.CONTINUOUS

Finite = Annotated[float, Field(allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Score = Annotated[float, Field(ge=0, le=4, allow_inf_nan=False)]
Index = Annotated[int, Field(ge=0)]
Vec3 = tuple[Finite, Finite, Finite]
Row4 = tuple[Finite, Finite, Finite, Finite]
Matrix4 = tuple[Row4, Row4, Row4, Row4]
GraspVec = Annotated[list[Finite], Field(min_length=GRASP_DIM, max_length=GRASP_DIM)]
UnitVec = Annotated[list[Unit], Field(min_length=UNIT_DIM, max_length=UNIT_DIM)]
Kernel = Annotated[str, Field(max_length=16)]
Text = Annotated[str, Field(max_length=4096)]


class _Doc(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Packed(_Doc):
    npz: Annotated[str, Field(max_length=MAX_FILE_BYTES)]


class Scene(_Doc):
    origin: Vec3
    plane: Optional[Row4]
    pool: Packed
    candidates: Packed
    palm_offset: Packed
    xi: Packed
    zeta: Packed
    voxels: Packed
    transform: Packed
    vertices: Packed
    faces: Packed


class ModelRef(_Doc):
    source: Text
    digest: Annotated[str, Field(max_length=128)]


class Trial(_Doc):
    trial: Index
    member: Index
    kernel: Kernel
    pose: Matrix4
    point: Vec3
    normal: Vec3
    roll: Finite
    standoff: Finite
    xi1: Unit
    xi2: Unit
    xi3: Unit
    zeta: Unit
    candidate: Index
    score: Score
    executed: GraspVec
    palm_offset: Finite
    request: GraspVec
    pool_candidate: Index
    accepted: Optional[bool] = None  # the robot's check's verdict (version 4; None: no check)
    rejected: Optional[Annotated[str, Field(max_length=500)]] = None  # told as a trial by `reject --count-as`


class Rejection(_Doc):
    """A proposal the robot could not plan, not counted as a trial (version 4: ``GraspSession.reject``)."""

    trial: Index
    member: Index
    executed: GraspVec
    palm_offset: Finite
    reason: Annotated[str, Field(max_length=500)]


class Pending(_Doc):
    trial: Index
    member: Index
    kernel: Kernel
    u: UnitVec
    candidate: Index
    request: GraspVec
    request_palm: Optional[Finite]
    grasp: GraspVec
    palm_offset: Finite
    accepted: Optional[bool] = None  # the robot's check's verdict (None: no check); False only under "keep"


class GPTensor(_Doc):
    shape: Annotated[list[Index], Field(max_length=4)]
    dtype: Literal["float64", "float32", "int64", "int32", "bool"]
    values: Annotated[list[Finite | Literal["inf", "-inf", "nan"]], Field(max_length=MAX_GP_VALUES)]


class EnginePending(_Doc):
    x: list[UnitVec]
    kernels: list[Kernel]


class NumpyGenerator(_Doc):
    bit_generator: Literal["PCG64"]
    state: dict[Literal["state", "inc"], Index]
    has_uint32: Index
    uinteger: Index


class EngineState(_Doc):
    t: Index
    U: list[list[UnitVec]]
    Y: list[list[Score]]
    used: list[list[Kernel]]
    fallbacks: dict[Kernel, Index]
    gp_state: Optional[Annotated[dict[Annotated[str, Field(max_length=200)], GPTensor], Field(max_length=64)]]
    generators: list[
        tuple[Annotated[str, Field(max_length=65536)], Annotated[str, Field(max_length=65536)], NumpyGenerator]
    ]
    pending: Optional[EnginePending]


class SessionDoc(_Doc):
    """The session file's schema (:mod:`.session` documents each part)."""

    version: Literal[1, 2, 3, 4]
    digest: Optional[Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]] = None
    task: Literal[catalog.TASKS]  # type: ignore[valid-type]
    seed: Seed
    members: Annotated[list[tuple[Literal[BO_METHODS], Index]], Field(min_length=1, max_length=MAX_MEMBERS)]  # type: ignore[valid-type]
    repair: bool
    model: ModelRef
    grasp_space: dict[str, Any]
    observation: dict[str, Any]
    settings: dict[str, Any]
    frame: Matrix4
    perception_seconds: Optional[Finite]
    scene: Scene
    initial: Annotated[list[Index], Field(max_length=MAX_TRIALS)]
    trials: Annotated[list[Trial], Field(max_length=MAX_MEMBERS * MAX_TRIALS)]
    rejected: Annotated[list[Rejection], Field(max_length=MAX_MEMBERS * MAX_TRIALS * 10)] = []
    pending: Optional[Annotated[list[Pending], Field(max_length=MAX_MEMBERS)]]
    engine: Optional[EngineState]


# ------------------------------------------------------------------ the seal


def seal(state: dict) -> str:
    """The SHA-256 of the document without its ``digest`` (keys sorted, compact separators)."""
    body = {k: v for k, v in state.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# ------------------------------------------------------------------ arrays


def pack(a: np.ndarray) -> dict:
    """An array as JSON: compressed .npy bytes in base64 (exact, any non-object dtype)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, a=np.asarray(a))
    return {"npz": base64.b64encode(buf.getvalue()).decode("ascii")}


def unpack(packed: dict, name: str, kinds: str, shape: Sequence[int | None], max_rows: int | None = None) -> np.ndarray:
    """A packed array whose header is checked before its data is read: dtype kind one of ``kinds`` (numpy's
    letters: b bool, i/u integers, f floats), ``shape`` with None for a free axis of at most ``max_rows``.
    Raises ValueError naming ``name``."""
    try:
        raw = base64.b64decode(packed["npz"], validate=True)
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            infos = z.infolist()
            if [i.filename for i in infos] != ["a.npy"]:
                raise ValueError(f"{name}: expected one array 'a.npy', found {[i.filename for i in infos][:4]}")
            with z.open(infos[0]) as f:
                return _read_npy(f, infos[0].file_size, name, kinds, shape, max_rows)
    except (binascii.Error, zipfile.BadZipFile, EOFError, KeyError, TypeError) as exc:
        raise ValueError(f"{name}: not a packed array ({type(exc).__name__}: {str(exc)[:80]})") from None


def _read_npy(f, size: int, name: str, kinds: str, shape: Sequence[int | None], max_rows: int | None) -> np.ndarray:
    fmt = np.lib.format
    version = fmt.read_magic(f)
    header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
    got, fortran, dtype = header(f, max_header_size=1024)
    if dtype.hasobject or dtype.kind not in kinds:
        raise ValueError(f"{name}: dtype {dtype} (expected kind {kinds})")
    if len(got) != len(shape) or any(s is not None and g != s for g, s in zip(got, shape)):
        raise ValueError(f"{name}: shape {got}, expected {tuple('N' if s is None else s for s in shape)}")
    if max_rows is not None and any(g > max_rows for g, s in zip(got, shape) if s is None):
        raise ValueError(f"{name}: shape {got} exceeds the bound of {max_rows:,} rows")
    count = int(np.prod(got, dtype=np.int64))
    nbytes = count * dtype.itemsize
    if nbytes > size:
        raise ValueError(f"{name}: the header's shape {got} needs {nbytes:,} bytes, the member holds {size:,}")
    data = f.read(nbytes)
    if len(data) != nbytes:
        raise ValueError(f"{name}: truncated ({len(data):,} of {nbytes:,} bytes)")
    a = np.frombuffer(data, dtype=dtype, count=count)
    a = a.reshape(got[::-1]).T if fortran else a.reshape(got)
    a = a.copy()
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise ValueError(f"{name}: {int((~np.isfinite(a)).sum())} values are NaN or infinite")
    return a


def decode_scene(scene: dict, resolution: int, max_candidates: int) -> dict[str, np.ndarray]:
    """The scene's arrays, each checked against its bound (:func:`unpack`) and its range."""
    out = {"pool": unpack(scene["pool"], "scene.pool", "iu", (None,), max_candidates)}
    n = len(out["pool"])
    specs = {
        "candidates": ("f", (n, GRASP_DIM)),
        "palm_offset": ("f", (n,)),
        "xi": ("f", (n, 3)),
        "zeta": ("f", (n,)),
        "voxels": ("buf", (resolution,) * 3),
        "transform": ("f", (4, 4)),
    }
    for key, (kinds, shape) in specs.items():
        out[key] = unpack(scene[key], f"scene.{key}", kinds, shape)
    out["vertices"] = unpack(scene["vertices"], "scene.vertices", "f", (None, 3), MAX_MESH_VERTICES)
    out["faces"] = unpack(scene["faces"], "scene.faces", "iu", (None, 3), MAX_MESH_FACES)
    _ranges(out, max_candidates)
    return out


def _ranges(a: dict[str, np.ndarray], max_candidates: int) -> None:
    if len(a["pool"]) == 0:
        raise ValueError("scene.pool: no candidates")
    if a["pool"].min() < 0 or a["pool"].max() >= max_candidates or len(np.unique(a["pool"])) != len(a["pool"]):
        raise ValueError(f"scene.pool: indices must be distinct and in [0, {max_candidates})")
    for key in ("xi", "zeta", "voxels"):
        v = a[key]
        if v.size and (v.min() < 0 or v.max() > 1):
            raise ValueError(f"scene.{key}: values outside [0, 1]")
    nv, f = len(a["vertices"]), a["faces"]
    if len(f) == 0 or nv == 0 or f.min() < 0 or f.max() >= nv:
        raise ValueError(f"scene.faces: {len(f):,} faces must index the {nv:,} vertices")


# ------------------------------------------------------------------ the whole document


def read_document(path: Path) -> dict:
    """The session file's JSON, size-capped before it is parsed."""
    if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
        raise BadData(f"{path}: {path.stat().st_size:,} bytes: a session file is at most {MAX_FILE_BYTES:,}")
    return read_json(path)


def settings_of(version: int, settings: dict[str, Any]) -> dict[str, Any]:
    """A file's session settings in today's meaning: files before version 3 wrote ``phi_lengthscale: 0`` for
    "the same as ``lengthscale``", which is null now (one meaning of unset); files before version 4 have no
    ``unaccepted`` and take ``raise`` (their proposals the robot rejected stood — the fault version 4 fixes)."""
    if version < 3 and settings.get("phi_lengthscale") == 0:
        settings = {**settings, "phi_lengthscale": None}
    if version < 4 and "unaccepted" not in settings:
        settings = {**settings, "unaccepted": "raise"}
    return settings


def check_document(path: Path, state: Any, planner) -> dict[str, np.ndarray]:
    """Steps 2–5 of the module docstring for a parsed ``state``; returns the scene's decoded arrays."""
    try:
        doc = SessionDoc.model_validate(state)
        SessionSettings.model_validate(settings_of(doc.version, doc.settings))
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        where = where if exc.title == "SessionDoc" else f"settings.{where}"
        raise BadData(
            f"{path}: not a valid session file: {where}: {err['msg']} "
            f"({exc.error_count()} problem{'s' if exc.error_count() > 1 else ''})"
        ) from None
    if doc.version >= 2 and doc.digest != seal(state):
        raise BadData(
            f"{path}: its contents do not match its digest — edited outside bakgrasp or damaged; "
            "refusing it (start a new session, or restore the file)"
        )
    try:
        arrays = decode_scene(state["scene"], planner.model.cfg.resolution, planner.space.robot().grasps_per_object)
        _consistent(doc, arrays)
    except ValueError as exc:
        raise BadData(f"{path}: {exc}") from None
    return arrays


def _consistent(doc: SessionDoc, arrays: dict[str, np.ndarray]) -> None:
    """The parts against each other (step 5)."""
    st = SessionSettings.model_validate(settings_of(doc.version, doc.settings))
    B, n = len(doc.members), len(arrays["pool"])
    if len(doc.initial) != st.n_init or any(i >= n for i in doc.initial):
        raise ValueError(f"initial: {st.n_init} candidate indices in [0, {n}) expected")
    e = doc.engine
    t = 0 if e is None else e.t
    if e is None and (doc.trials or doc.pending):
        raise ValueError("trials or a pending proposal without the engine's state")
    if e is not None:
        _engine_shapes(e, B, st.trials)
    if len(doc.trials) != t * B:
        raise ValueError(f"trials: {len(doc.trials)} records, the engine holds {t} trials × {B} members")
    for k, rec in enumerate(doc.trials):
        if (rec.trial, rec.member) != (k // B, k % B) or rec.candidate >= n:
            raise ValueError(
                f"trials[{k}]: trial {rec.trial}, member {rec.member}, candidate {rec.candidate} out of order or range"
            )
        if rec.score != e.Y[rec.member][rec.trial]:
            raise ValueError(
                f"trials[{k}]: score {rec.score:g}, the engine's data holds {e.Y[rec.member][rec.trial]:g}"
            )
    _pending(doc, B, n, t)


def _engine_shapes(e: EngineState, B: int, trials: int) -> None:
    if e.t > trials or len(e.generators) != B:
        raise ValueError(f"engine: {len(e.generators)} members at trial {e.t}, expected {B} × ≤ {trials}")
    for key in ("U", "Y", "used"):
        rows = getattr(e, key)
        if len(rows) != B or any(len(r) != e.t for r in rows):
            raise ValueError(f"engine.{key}: expected {B} members × {e.t} trials")
    if e.gp_state is not None:
        total = 0
        for k, v in e.gp_state.items():
            size = int(np.prod(v.shape, dtype=np.int64))
            total += size
            if size != len(v.values) or total > MAX_GP_VALUES:
                raise ValueError(f"engine.gp_state.{k}: shape {v.shape} for {len(v.values)} values")


def _pending(doc: SessionDoc, B: int, n: int, t: int) -> None:
    ep = None if doc.engine is None else doc.engine.pending
    if doc.pending is None:  # the engine may hold this trial's proposal once the robot rejected it
        if ep is not None and not any(r.trial == t for r in doc.rejected):
            raise ValueError("engine.pending: a proposal the session does not hold")
        return
    if ep is None or len(doc.pending) != B or len(ep.x) != B or len(ep.kernels) != B:
        raise ValueError(f"pending: {len(doc.pending)} proposals, expected one per member ({B}) in both parts")
    for b, p in enumerate(doc.pending):
        if (p.trial, p.member) != (t, b) or p.candidate >= n:
            raise ValueError(
                f"pending[{b}]: trial {p.trial}, member {p.member}, candidate {p.candidate} out of order or range"
            )
