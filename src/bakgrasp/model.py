"""The TOG-CNN: voxel grid + grasp + task → stability scores ξ̂1–ξ̂3 and task suitability ζ̂ (paper Sec. 3.2).

    V [B,1,50,50,50] ─ conv5/2 (16) ─ dropout 0.5 ─ conv3/2 (32) ─ conv3/2 (64) ─ conv3/2 (64) ─ FC 128 = g
                          │ F1 25³                    │ F2 13³          │ F3 7³
    (every conv: GroupNorm + ReLU; F1 is tapped before the dropout)
    grasp f ∈ R⁸ ── local features: F1, F2, F3 sampled trilinearly at the grasp point (16+32+64)
               ├── crop (model.crop_dim > 0): V's occupancy on a lattice in the gripper frame about the
               │   contact (:func:`gripper_crop`) → MLP → crop_dim
               └── MLP 8→64
    trunk  h = MLP([g, local, crop, grasp code]) → 256 → 256    (once per grasp)
    ξ̂ = sigmoid(W_ξ h) ∈ [0,1]³                                  (task-independent)
    ζ̂ = sigmoid(MLP([h, one-hot(t)]) → 64 → 1)                   (per grasp × task)

The voxel encoder runs once per object for all its grasps and tasks (:meth:`TOGCNN.encode`), the trunk
once per grasp, only the small task head per (grasp, task) pair: scoring an object's 4,500 grasps × its
tasks is one :meth:`TOGCNN.score` call.  Beyond the paper's global code g, the head sees the encoder's
feature maps at the grasp point (as in convolutional occupancy networks): which part a point lies on is a
local question; and, with the crop, the occupancy the fingers meet, at the grid's own resolution, in the
gripper's frame (as VGN, GIGA and GQ-CNN feed their heads gripper-aligned local geometry).
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import ValidationError
from torch import nn

from .errors import BadData, MissingInput
from .grasp import encode, feature_axes, feature_point
from .io import atomic_path
from .schema import GraspSpace, ModelConfig

N_TASKS = 6


def pick_device(name: str) -> torch.device:
    """``auto`` → CUDA when present, else CPU; any other name as torch spells it."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


class MaskDropout(nn.Module):
    """Element-wise dropout, x·m/(1 − p) with m = [b ≥ 256·p], b uniform random bytes from torch's generator:
    ``nn.Dropout`` in distribution for p a multiple of 1/256 (0.5 is; other p are rounded to the nearest),
    drawn ~5× faster on the CPU than the Bernoulli sampler ``nn.Dropout`` uses — the first layer's maps
    are the largest tensor of a training step."""

    def __init__(self, p: float):
        super().__init__()
        self.p = float(p)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        cut = min(round(256 * self.p), 255)
        keep = torch.randint(0, 256, x.shape, dtype=torch.uint8, device=x.device) >= cut
        return x * keep.to(x.dtype) * (256.0 / (256 - cut))


def sample_trilinear(m: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Trilinear features of maps m [B, C, D, H, W] at normalised points u [B, G, 3] ∈ [−1, 1] (axis order
    D, H, W) → [B, G, C]; exactly ``F.grid_sample(..., align_corners=False, padding_mode="border")``.

    Index i = ((u + 1)·S − 1)/2 clamped to [0, S − 1]; each point's value is the weighted sum of its 8
    neighbours' rows of the channels-last map — one ``F.embedding_bag`` (sum mode, per-sample weights)
    forward, one index-add backward (:class:`_Trilinear`): on the CPU ~40× faster forward than
    grid_sample for one object's 4,500 grasps, and several times faster backward."""
    B, C, D, H, W = m.shape
    index, w = _corners(m.shape, u)
    table = m.permute(0, 2, 3, 4, 1).reshape(B * D * H * W, C)
    if torch.is_grad_enabled() and m.requires_grad:
        return _Trilinear.apply(table, index, w.to(m.dtype))
    return _bag(table, index, w.to(m.dtype))


def _bag(table: torch.Tensor, index: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    B, G, K = index.shape
    out = F.embedding_bag(index.reshape(-1, K), table, per_sample_weights=w.reshape(-1, K), mode="sum")
    return out.reshape(B, G, table.shape[1])


def _corners(shape: torch.Size, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(flat row index [B, G, 8] of the 8 neighbours in a channels-last [B·D·H·W, C] map, their weights)."""
    B, C, D, H, W = shape
    size = torch.tensor([D, H, W], device=u.device, dtype=torch.float32)
    i = (((u.float() + 1.0) * size - 1.0) / 2.0).clamp(min=0).minimum(size - 1)  # grid_sample's index, clamped
    i0 = i.floor()
    frac = i - i0
    corner = _CORNERS.to(u.device)  # [8, 3] in {0, 1}
    cells = (i0.long()[..., None, :] + corner).minimum((size - 1).long())  # [B, G, 8, 3]
    index = (cells[..., 0] * H + cells[..., 1]) * W + cells[..., 2]
    index = index + (torch.arange(B, device=u.device) * (D * H * W))[:, None, None]
    w = torch.where(corner.bool(), frac[..., None, :], 1.0 - frac[..., None, :]).prod(dim=-1)  # [B, G, 8]
    return index, w


_CORNERS = torch.tensor([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


class _Trilinear(torch.autograd.Function):
    """Forward: the weighted 8-row sums (``F.embedding_bag``); backward: one index-add of the weighted output
    gradient into the channels-last table (contiguous C-vectors; deterministic on the CPU) — embedding_bag's
    own backward is slow on the CPU."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, index: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(index, w)
        ctx.rows = table.shape[0]
        return _bag(table, index, w)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        index, w = ctx.saved_tensors
        C = grad.shape[-1]
        out = grad.new_zeros(ctx.rows, C)
        out.index_add_(0, index.reshape(-1), (grad[..., None, :] * w[..., None].to(grad.dtype)).reshape(-1, C))
        return out, None, None


def crop_offsets(lattice: tuple[int, int, int], span: tuple[float, float, float]) -> torch.Tensor:
    """[K, 3] gripper-frame offsets (x_g, y_g, z_g), in voxels, of a ``lattice`` of points evenly spanning
    ``span`` and centred on the contact (one point on an axis sits at 0); K = the lattice's product, x-major."""
    axes = [torch.linspace(-s / 2, s / 2, n) if n > 1 else torch.zeros(1) for n, s in zip(lattice, span)]
    return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, 3)


def gripper_crop(voxels: torch.Tensor, f: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """The occupancy [B, G, K] at each grasp's gripper-frame lattice ``offsets`` [K, 3] (voxels) about its
    contact: grasps f [B, G, 8] (the grid frame of :func:`~bakgrasp.grasp.encode`) on ``voxels`` [B, 1, D,
    D, D].  Trilinear, zero outside the grid: exactly ``scipy.ndimage.map_coordinates(vox, T·p + R·o − ½,
    order=1, mode="grid-constant")``; differentiable in f."""
    B, G, D = f.shape[0], f.shape[1], voxels.shape[-1]
    f = f.float()
    # in grid_sample's axis order (W, H, D): the small per-grasp tensors reversed, not the K-fold points
    R = feature_axes(f).flip(-2) / (D / 2.0)  # rows: the axes' W, H, D components, per normalised unit
    q = torch.matmul(R, offsets.T).transpose(-1, -2) + feature_point(f).flip(-1)[..., None, :]
    return sample_occupancy(voxels.float(), q.reshape(B, -1, 3)).reshape(B, G, len(offsets))


def sample_occupancy(voxels: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Trilinear values [B, N] of one-channel grids [B, 1, D, H, W] at normalised points u [B, N, 3] in
    grid_sample's axis order (W, H, D), zero outside: ``F.grid_sample`` (for one channel its kernel beats a
    gather of 8 rows per point), the points split over the CPU threads (the kernel runs one grid per thread)."""
    B, N = u.shape[:2]
    threads = torch.get_num_threads()
    split = max(1, min(threads, N // 4096)) if B < threads else 1
    pad = (-N) % split
    g = (F.pad(u, (0, 0, 0, pad)) if pad else u).reshape(B * split, -1, 1, 1, 3)
    v = voxels.repeat_interleave(split, dim=0) if split > 1 else voxels
    out = F.grid_sample(v, g, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.reshape(B, -1)[:, :N]


class VoxelEncoding(dict):
    """Per-object encoder outputs: ``g`` [B, global_dim], feature maps ``maps`` (list of [B, C, D, D, D]) and,
    for a network with the gripper-frame crop, the grid ``voxels`` [B, 1, D, D, D] it samples."""


class TOGCNN(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        c1, c2, c3, c4 = cfg.channels
        self.conv1 = nn.Conv3d(1, c1, 5, stride=2, padding=2)
        self.drop1 = MaskDropout(cfg.dropout)  # the paper's dropout 0.5 in the first layer
        self.conv2 = nn.Conv3d(c1, c2, 3, stride=2, padding=1)
        self.conv3 = nn.Conv3d(c2, c3, 3, stride=2, padding=1)
        self.conv4 = nn.Conv3d(c3, c4, 3, stride=2, padding=1)
        self.norms = nn.ModuleList(nn.GroupNorm(min(8, c), c) for c in (c1, c2, c3, c4))
        side = cfg.resolution
        for _ in range(4):
            side = (side + 1) // 2
        self.fc = nn.Linear(c4 * side**3, cfg.global_dim)
        self.grasp_mlp = nn.Sequential(
            nn.Linear(8, cfg.grasp_dim), nn.ReLU(), nn.Linear(cfg.grasp_dim, cfg.grasp_dim), nn.ReLU()
        )
        self.crop_mlp = None
        if cfg.crop_dim:  # the gripper-frame occupancy crop (module docstring)
            self.register_buffer("crop_offsets", crop_offsets(cfg.crop, cfg.crop_span), persistent=False)
            self.crop_mlp = nn.Sequential(
                nn.Linear(len(self.crop_offsets), cfg.crop_dim),
                nn.ReLU(),
                nn.Linear(cfg.crop_dim, cfg.crop_dim),
                nn.ReLU(),
            )
        trunk_in = cfg.global_dim + c1 + c2 + c3 + cfg.crop_dim + cfg.grasp_dim
        self.trunk = nn.Sequential(
            nn.Linear(trunk_in, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU()
        )
        self.xi_head = nn.Linear(cfg.hidden, 3)
        self.task_head = nn.Sequential(
            nn.Linear(cfg.hidden + N_TASKS, cfg.task_hidden), nn.ReLU(), nn.Linear(cfg.task_hidden, 1)
        )
        self.float()  # float32 whatever torch's default dtype is (BoTorch code sets float64 globally)

    # ------------------------------------------------------------------ stages of the forward pass

    def encode(self, voxels: torch.Tensor) -> VoxelEncoding:
        """voxels [B, 1, D, D, D] → global code and feature maps (once per object)."""
        n1, n2, n3, n4 = self.norms
        with torch.autocast(voxels.device.type, enabled=False):  # one input channel: fp32 is faster here
            f1 = F.relu(n1(self.conv1(voxels.float())))
        f2 = F.relu(n2(self.conv2(self.drop1(f1))))
        f3 = F.relu(n3(self.conv3(f2)))
        f4 = F.relu(n4(self.conv4(f3)))
        g = F.relu(self.fc(f4.flatten(1)))
        enc = VoxelEncoding(g=g, maps=[f1, f2, f3])
        if self.crop_mlp is not None:
            enc["voxels"] = voxels
        return enc

    def grasp_code(self, enc: VoxelEncoding, grasps: torch.Tensor) -> torch.Tensor:
        """grasps [B, G, 8] (features of :mod:`bakgrasp.learn.dataset`) → trunk h [B, G, hidden].

        The trunk's first layer on [g, local, grasp code] is split: its g part, the same for every grasp of
        an object, is computed once per object and broadcast (W·[g; r] = W_g·g + W_r·r)."""
        grasps = grasps.float()
        dtype = enc["g"].dtype  # bf16 under autocast: the trunk's inputs in one precision, no casts between
        local = [sample_trilinear(m, feature_point(grasps)).to(dtype) for m in enc["maps"]]
        first, gd = self.trunk[0], enc["g"].shape[-1]
        per_object = F.linear(enc["g"], first.weight[:, :gd], first.bias)[:, None, :]  # [B, 1, hidden]
        if self.crop_mlp is not None:
            local.append(self.crop_mlp(gripper_crop(enc["voxels"], grasps, self.crop_offsets).to(dtype)).to(dtype))
        r = torch.cat([*local, self.grasp_mlp(grasps).to(dtype)], dim=-1)
        h = F.relu(F.linear(r, first.weight[:, gd:]) + per_object)
        return self.trunk[3](self.trunk[2](h))

    def heads(self, h: torch.Tensor, tasks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """h [B, G, H], task ids [T] (long) → (ξ̂ [B, G, 3] in [0,1], ζ logits [B, G, T])."""
        xi = torch.sigmoid(self.xi_head(h))
        B, G, H = h.shape
        onehot = F.one_hot(tasks, N_TASKS).to(h.dtype)  # [T, 6]
        first = self.task_head[0]
        # Linear([h, onehot]) = W_h h + W_t onehot + b: the h part once per grasp, the task part per task
        a = F.linear(h, first.weight[:, :H]) + first.bias  # [B, G, th]
        b = F.linear(onehot, first.weight[:, H:])  # [T, th]
        z = self.task_head[2](F.relu(a[:, :, None, :] + b[None, None])).squeeze(-1)  # [B, G, T]
        return xi, z

    def forward(
        self, voxels: torch.Tensor, grasps: torch.Tensor, tasks: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(ξ̂ [B, G, 3], ζ logits [B, G, T]) for every grasp × task (all six tasks by default)."""
        if tasks is None:
            tasks = torch.arange(N_TASKS, device=grasps.device)
        return self.heads(self.grasp_code(self.encode(voxels), grasps), tasks)

    @torch.no_grad()
    def score(
        self,
        voxels: torch.Tensor,
        grasps: torch.Tensor,
        tasks: torch.Tensor | None = None,
        chunk: int = 8192,
        precision: str = "auto",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Eval-mode scores of one object's grasps: voxels [1,1,D,D,D], grasps [G, 8] → (ξ̂ [G,3], ζ̂ [G,T])
        in fp32; computed in bf16 where :func:`use_bf16` says it pays (``precision``: auto | fp32 | bf16)."""
        with autocast(voxels.device, precision):
            xi, z = self._score(voxels, grasps, tasks, chunk)
        return xi.float(), z.float()

    def _score(self, voxels, grasps, tasks, chunk):
        enc = self.encode(voxels)
        if tasks is None:
            tasks = torch.arange(N_TASKS, device=grasps.device)
        xs, zs = [], []
        for i in range(0, len(grasps), chunk):
            xi, z = self.heads(self.grasp_code(enc, grasps[None, i : i + chunk]), tasks)
            xs.append(xi[0])
            zs.append(torch.sigmoid(z[0]))
        return torch.cat(xs), torch.cat(zs)


def score_grasps(
    model: TOGCNN,
    voxels,
    transform,
    grasps,
    d_scale: float,
    device: str | torch.device = "cpu",
    tasks: torch.Tensor | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(ξ̂ [G, 3], ζ̂ [G, T]) as float32 arrays of one object's object-frame ``grasps`` [G, 7] on its ``voxels``
    [D, D, D] (or [1, D, D, D]): the grasps encoded in the voxel frame by ``transform``, one :meth:`TOGCNN.score`."""
    vox = np.asarray(voxels, dtype=np.float32)
    vox = vox.reshape(vox.shape[-3:])
    feats = encode(
        np.asarray(grasps, dtype=np.float64), np.asarray(transform, dtype=np.float64), vox.shape[-1], d_scale
    )
    xi, z = model.score(
        torch.from_numpy(vox)[None, None].to(device),
        torch.from_numpy(feats).to(device),
        None if tasks is None else tasks.to(device),
    )
    return xi.cpu().numpy(), z.cpu().numpy()


def use_bf16(device: torch.device, precision: str) -> bool:
    """bf16 autocast: always on CUDA under ``auto``; on a CPU only where it has bf16 instructions
    (AVX-512 BF16 / AMX: there the trunk's matrix products run ~3× faster; elsewhere bf16 is emulated
    and slower than fp32, so ``auto`` keeps fp32)."""
    if precision == "fp32":
        return False
    if precision == "bf16" or device.type == "cuda":
        return True
    return bool(torch.cpu._is_avx512_bf16_supported())


def machine_info(device: str | torch.device, precision: str) -> dict:
    """What a report's numbers depend on beyond the config: the precision ``precision`` resolves to here
    (bf16 autocast only where the CPU has bf16 instructions), the device, the CPU and torch."""
    dev = torch.device(device)
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in open("/proc/cpuinfo", encoding="utf-8")
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        pass
    return {
        "precision": "bf16" if use_bf16(dev, precision) else "fp32",
        "device": str(dev),
        "cpu": cpu,
        "bf16_instructions": bool(torch.cpu._is_avx512_bf16_supported()),
        "torch": torch.__version__,
    }


def autocast(device: torch.device, precision: str):
    """The mixed-precision context of ``precision`` (auto | fp32 | bf16); the first convolution stays fp32."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=use_bf16(device, precision))


def save_model(path, model: TOGCNN, meta: dict) -> None:
    """Weights + architecture as plain tensors and primitives (loadable with ``weights_only=True``)."""
    with atomic_path(path) as tmp:
        torch.save({"state_dict": model.state_dict(), "config": model.cfg.to_dict(), "meta": meta}, tmp)


def model_space(meta: dict, path="model") -> GraspSpace:
    """The grasp space a model was trained with (``meta["grasp"]``); a model without one raises naming it."""
    if "grasp" not in meta:
        raise BadData(
            f"{path}: the model has no grasp space in its metadata (trained by an older bakgrasp): "
            "run the train stage again"
        )
    return GraspSpace.model_validate(meta["grasp"])


MAX_MODEL_BYTES = 1 << 30  # the paper's network is ~30 MB


def load_model(path, device: str | torch.device = "cpu") -> tuple[TOGCNN, dict]:
    """A trained model and its metadata; a missing, truncated, oversized or foreign file raises naming it.

    The file is read with ``weights_only=True`` (no code runs); its architecture is validated
    (:class:`~bakgrasp.schema.ModelConfig`'s bounds) and every tensor's shape and dtype compared with the
    network that architecture builds on the ``meta`` device (no memory) before the real one is built."""
    p = Path(path)
    if not p.is_file():
        raise MissingInput(f"{p} is missing: run the train stage first (or point at a trained model)")
    if p.stat().st_size > MAX_MODEL_BYTES:
        raise BadData(f"{p}: {p.stat().st_size:,} bytes: a bakgrasp model is at most {MAX_MODEL_BYTES:,}")
    try:
        blob = torch.load(p, map_location="cpu", weights_only=True)
        cfg = ModelConfig.model_validate(_before_crop(blob["config"]))
        _check_tensors(cfg, blob["state_dict"])
        model = TOGCNN(cfg)
        model.load_state_dict(blob["state_dict"])
    except Exception as exc:  # noqa: BLE001 — truncated zip, foreign pickle, other architecture
        raise BadData(f"{p}: not a loadable bakgrasp model ({_reason(exc)})") from None
    model.to(device).eval()
    meta = blob.get("meta", {})
    if not isinstance(meta, dict):
        raise BadData(f"{p}: the model's metadata is not a mapping")
    return model, meta


NO_CROP = {"crop_dim": 0, "crop": (1, 1, 1), "crop_span": (1.0, 1.0, 1.0)}  # a model saved before the crop


def _before_crop(config):
    """A model file from before the gripper-frame crop has no crop keys: it is a network without one."""
    if isinstance(config, dict) and not any(k in config for k in NO_CROP):
        return {**config, **NO_CROP}
    return config


def _reason(exc: Exception) -> str:
    """One line: a configuration error names its key (``config.hidden: …``)."""
    if isinstance(exc, ValidationError):
        err = exc.errors()[0]
        return f"config.{'.'.join(str(x) for x in err['loc'])}: {err['msg']}"
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {msg[:200]}"


def _check_tensors(cfg: ModelConfig, state: dict) -> None:
    """Every tensor of ``state`` has the name, shape and dtype of the network ``cfg`` builds (built on the
    meta device: shapes only, no memory)."""
    if not isinstance(state, dict):
        raise ValueError("state_dict is not a mapping")
    with torch.device("meta"):
        want = {k: (tuple(v.shape), v.dtype) for k, v in TOGCNN(cfg).state_dict().items()}
    got = {k: (tuple(v.shape), v.dtype) if isinstance(v, torch.Tensor) else None for k, v in state.items()}
    if set(got) != set(want):
        extra, missing = sorted(set(got) - set(want)), sorted(set(want) - set(got))
        raise ValueError(
            f"tensors differ from the architecture ({len(extra)} unexpected, e.g. "
            f"{next(iter(extra), None)}; {len(missing)} missing, e.g. {next(iter(missing), None)})"
        )
    bad = [k for k in want if got[k] != want[k]]
    if bad:
        raise ValueError(f"{bad[0]}: {got[bad[0]]}, the architecture needs {want[bad[0]]}")
