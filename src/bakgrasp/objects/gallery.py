"""A picture of the dataset: a grid of objects, faces coloured by part, with a legend per object."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..plotting import pyplot, save_png
from .store import ObjectRecord

PART_COLOURS = np.array(
    [
        (0.22, 0.49, 0.72),
        (0.89, 0.10, 0.11),
        (0.30, 0.69, 0.29),
        (1.00, 0.50, 0.00),
        (0.60, 0.31, 0.64),
        (0.65, 0.34, 0.16),
        (0.97, 0.51, 0.75),
        (0.60, 0.60, 0.60),
    ]
)
UNLABELLED = (0.75, 0.75, 0.75)


def _pick(entries: list[dict[str, Any]], per_category: int, max_objects: int) -> list[dict[str, Any]]:
    taken: dict[str, int] = {}
    picked = []
    for e in entries:
        if taken.get(e["category"], 0) < per_category:
            picked.append(e)
            taken[e["category"]] = taken.get(e["category"], 0) + 1
    return picked[:max_objects]


def draw_mesh(
    ax: Any, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray, view: tuple[float, float] = (22.0, -60.0)
) -> None:
    """Shaded triangles on a 3-D axis (Lambert shading against a fixed light), equal aspect."""
    tris = vertices[faces]
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.4, -0.5, 0.77])
    shade = 0.45 + 0.55 * np.abs(n @ (light / np.linalg.norm(light)))
    fc = np.clip(colours * shade[:, None], 0, 1)
    ax.add_collection3d(Poly3DCollection(tris, facecolors=fc, edgecolors="none", linewidths=0))
    equal_axes(ax, vertices, view)


def equal_axes(ax: Any, points: np.ndarray, view: tuple[float, float] = (22.0, -60.0), zoom: float = 1.35) -> None:
    """A cube of axes around ``points`` (equal aspect), the given view, no axis decorations."""
    lo, hi = points.min(0), points.max(0)
    c, r = (lo + hi) / 2, float((hi - lo).max()) / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1), zoom=zoom)
    ax.view_init(*view)
    ax.set_axis_off()


def part_colours(face_part: np.ndarray) -> np.ndarray:
    col = np.tile(np.asarray(UNLABELLED), (len(face_part), 1))
    ok = face_part >= 0
    col[ok] = PART_COLOURS[face_part[ok] % len(PART_COLOURS)]
    return col


def render_gallery(
    folder: Path, entries: list[dict[str, Any]], out: Path, per_category: int = 2, max_objects: int = 26, cols: int = 6
) -> Path:
    plt = pyplot()

    picked = _pick(entries, per_category, max_objects)
    rows = max(1, int(np.ceil(len(picked) / cols)))
    fig = plt.figure(figsize=(cols * 2.6, rows * 3.1 + 0.6), dpi=110)
    for k, e in enumerate(picked):
        rec = ObjectRecord.load(Path(folder) / e["file"])
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        # show the long axis (x) horizontally, tools lying as on a table
        draw_mesh(ax, rec.vertices, rec.faces, part_colours(rec.face_part))
        ax.set_title(f"{rec.category} · {rec.variant} · {max(rec.extents) * 100:.1f} cm", fontsize=8, y=0.98)
        present = sorted(set(int(p) for p in rec.face_part if p >= 0))
        handles = [Patch(color=PART_COLOURS[p % len(PART_COLOURS)], label=rec.part_names[p]) for p in present]
        if not handles:
            handles = [Patch(color=UNLABELLED, label="unlabelled (task labels masked)")]
        ax.legend(
            handles=handles,
            loc="lower center",
            fontsize=6,
            ncol=len(handles),
            frameon=False,
            bbox_to_anchor=(0.5, -0.02),
            handlelength=1.0,
            columnspacing=0.8,
        )
    fig.suptitle("bakgrasp objects, coloured by part", fontsize=11)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.02, top=1 - 0.5 / (rows * 3.1 + 0.6), wspace=0.02, hspace=0.12)
    return save_png(fig, out)
