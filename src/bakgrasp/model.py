"""The TOG-CNN: voxel grid + grasp + task → stability scores ξ̂1–ξ̂3 and task suitability ζ̂ (paper Sec. 3.2).

    V [B,1,50,50,50] ─ conv5/2 (16) ─ dropout 0.5 ─ conv3/2 (32) ─ conv3/2 (64) ─ conv3/2 (64) ─ FC 128 = g
                          │ F1 25³                    │ F2 13³          │ F3 7³
    (every conv: GroupNorm + ReLU; F1 is tapped before the dropout)
    grasp f ∈ R⁸ ── local features: F1, F2, F3 sampled trilinearly at the grasp point (16+32+64)
               └── MLP 8→64
    trunk  h = MLP([g, local, grasp code]) → 256 → 256          (once per grasp)
    ξ̂ = sigmoid(W_ξ h) ∈ [0,1]³                                  (task-independent)
    ζ̂ = sigmoid(MLP([h, one-hot(t)]) → 64 → 1)                   (per grasp × task)

The voxel encoder runs once per object for all its grasps and tasks (:meth:`TOGCNN.encode`), the trunk
once per grasp, only the small task head per (grasp, task) pair: scoring an object's 4,500 grasps × its
tasks is one :meth:`TOGCNN.score` call.  Beyond the paper's global code g, the head sees the encoder's
feature maps at the grasp point (as in convolutional occupancy networks): which part a point lies on is a
local question.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .schema import ModelConfig

N_TASKS = 6


class VoxelEncoding(dict):
    """Per-object encoder outputs: ``g`` [B, global_dim] and feature maps ``maps`` (list of [B, C, D, D, D])."""


class TOGCNN(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        c1, c2, c3, c4 = cfg.channels
        self.conv1 = nn.Conv3d(1, c1, 5, stride=2, padding=2)
        self.drop1 = nn.Dropout(cfg.dropout)  # the paper's dropout 0.5 in the first layer
        self.conv2 = nn.Conv3d(c1, c2, 3, stride=2, padding=1)
        self.conv3 = nn.Conv3d(c2, c3, 3, stride=2, padding=1)
        self.conv4 = nn.Conv3d(c3, c4, 3, stride=2, padding=1)
        self.norms = nn.ModuleList(nn.GroupNorm(min(8, c), c) for c in (c1, c2, c3, c4))
        side = cfg.resolution
        for _ in range(4):
            side = (side + 1) // 2
        self.fc = nn.Linear(c4 * side ** 3, cfg.global_dim)
        self.grasp_mlp = nn.Sequential(nn.Linear(8, cfg.grasp_dim), nn.ReLU(), nn.Linear(cfg.grasp_dim, cfg.grasp_dim),
                                       nn.ReLU())
        trunk_in = cfg.global_dim + c1 + c2 + c3 + cfg.grasp_dim
        self.trunk = nn.Sequential(nn.Linear(trunk_in, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, cfg.hidden),
                                   nn.ReLU())
        self.xi_head = nn.Linear(cfg.hidden, 3)
        self.task_head = nn.Sequential(nn.Linear(cfg.hidden + N_TASKS, cfg.task_hidden), nn.ReLU(),
                                       nn.Linear(cfg.task_hidden, 1))
        self.float()  # float32 whatever torch's default dtype is (BoTorch code sets float64 globally)

    # ------------------------------------------------------------------ stages of the forward pass

    def encode(self, voxels: torch.Tensor) -> VoxelEncoding:
        """voxels [B, 1, D, D, D] → global code and feature maps (once per object)."""
        n1, n2, n3, n4 = self.norms
        f1 = F.relu(n1(self.conv1(voxels.float())))
        f2 = F.relu(n2(self.conv2(self.drop1(f1))))
        f3 = F.relu(n3(self.conv3(f2)))
        f4 = F.relu(n4(self.conv4(f3)))
        g = F.relu(self.fc(f4.flatten(1)))
        return VoxelEncoding(g=g, maps=[f1, f2, f3])

    def grasp_code(self, enc: VoxelEncoding, grasps: torch.Tensor) -> torch.Tensor:
        """grasps [B, G, 8] (features of :mod:`bakgrasp.learn.dataset`) → trunk h [B, G, hidden]."""
        grasps = grasps.float()
        B, G, _ = grasps.shape
        # grid_sample wants (x, y, z) = (W, H, D) order; our voxel index order is (D, H, W) = (u0, u1, u2)
        loc = grasps[..., [2, 1, 0]].reshape(B, G, 1, 1, 3)
        local = [F.grid_sample(m, loc.to(m.dtype), mode="bilinear", padding_mode="border", align_corners=False)
                 .reshape(B, m.shape[1], G).transpose(1, 2) for m in enc["maps"]]
        g = enc["g"][:, None, :].expand(B, G, enc["g"].shape[-1])
        return self.trunk(torch.cat([g, *local, self.grasp_mlp(grasps)], dim=-1))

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

    def forward(self, voxels: torch.Tensor, grasps: torch.Tensor,
                tasks: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(ξ̂ [B, G, 3], ζ logits [B, G, T]) for every grasp × task (all six tasks by default)."""
        if tasks is None:
            tasks = torch.arange(N_TASKS, device=grasps.device)
        return self.heads(self.grasp_code(self.encode(voxels), grasps), tasks)

    @torch.no_grad()
    def score(self, voxels: torch.Tensor, grasps: torch.Tensor, tasks: torch.Tensor | None = None,
              chunk: int = 8192) -> tuple[torch.Tensor, torch.Tensor]:
        """Eval-mode scores of one object's grasps: voxels [1,1,D,D,D], grasps [G, 8] → (ξ̂ [G,3], ζ̂ [G,T])."""
        enc = self.encode(voxels)
        if tasks is None:
            tasks = torch.arange(N_TASKS, device=grasps.device)
        xs, zs = [], []
        for i in range(0, len(grasps), chunk):
            xi, z = self.heads(self.grasp_code(enc, grasps[None, i:i + chunk]), tasks)
            xs.append(xi[0])
            zs.append(torch.sigmoid(z[0]))
        return torch.cat(xs), torch.cat(zs)


def save_model(path, model: TOGCNN, meta: dict) -> None:
    """Weights + architecture as plain tensors and primitives (loadable with ``weights_only=True``)."""
    from .io import atomic_path

    with atomic_path(path) as tmp:
        torch.save({"state_dict": model.state_dict(), "config": model.cfg.to_dict(), "meta": meta}, tmp)


def load_model(path, device: str | torch.device = "cpu") -> tuple[TOGCNN, dict]:
    """A trained model and its metadata; a missing, truncated or foreign file raises naming it."""
    from pathlib import Path

    from .errors import BadData, MissingInput

    p = Path(path)
    if not p.is_file():
        raise MissingInput(f"{p} is missing: run the train stage first (or point at a trained model)")
    try:
        blob = torch.load(p, map_location=device, weights_only=True)
        model = TOGCNN(ModelConfig.model_validate(blob["config"])).to(device)
        model.load_state_dict(blob["state_dict"])
    except Exception as exc:  # noqa: BLE001 — truncated zip, foreign pickle, other architecture
        raise BadData(f"{p}: not a loadable bakgrasp model ({type(exc).__name__}: {str(exc)[:200]})") from None
    model.eval()
    return model, blob.get("meta", {})
