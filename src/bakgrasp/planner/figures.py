"""Pictures of the planner's output: a ranking's top grasps as grippers on the object, a session's trials.

Both draw in the input's frame and units.  The gripper is drawn as the operator page draws it (palm and
two fingers as boxes in the gripper frame of :mod:`bakgrasp.grasp`: z_g the approach, y_g the closing).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..objects.gallery import equal_axes
from ..plotting import pyplot, save_png
from ..schema import GripperSpec

VIEWS = ((24.0, -60.0), (24.0, 120.0))  # two sides of the object


def gripper_segments(T: np.ndarray, spec: GripperSpec, scale: float = 1.0) -> np.ndarray:
    """[S, 2, 3] line segments of the gripper at pose T (4 × 4, units ``scale`` per metre)."""
    h, w, L, P = (spec.opening / 2, spec.finger_width / 2, spec.finger_length, spec.palm_width / 2)
    boxes = [
        ((-w, -P, -0.3 * L), (w, P, 0.0)),
        ((-w, h, 0.0), (w, h + 0.2 * w, L)),
        ((-w, -h - 0.2 * w, 0.0), (w, -h, L)),
    ]
    edges = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
    out = []
    for a, b in boxes:
        corners = np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])]) * scale
        world = corners @ np.asarray(T)[:3, :3].T + np.asarray(T)[:3, 3]
        out += [(world[i], world[j]) for i, j in edges]
    return np.asarray(out)


def ranking_picture(ranking, spec: GripperSpec, path: str | Path, by: str = "xi2") -> Path:
    """The object (input frame) with the ranking's grippers coloured by ξ̂2 and labelled by rank, seen from
    two sides."""
    plt = pyplot()
    mesh = ranking.mesh()
    scale = float(np.cbrt(np.linalg.det(ranking.frame[:3, :3])))
    cmap, xi2 = plt.get_cmap("viridis"), np.asarray(ranking.xi)[:, 1]
    lo, hi = float(xi2.min()), float(xi2.max()) + 1e-9
    fig = plt.figure(figsize=(11, 5.2))
    for j, view in enumerate(VIEWS):
        ax = fig.add_subplot(1, 2, j + 1, projection="3d", computed_zorder=False)
        ax.plot_trisurf(*mesh.vertices.T, triangles=mesh.faces, color=(0.8, 0.8, 0.85), alpha=0.25, linewidth=0)
        for r in range(len(ranking) - 1, -1, -1):  # the best drawn last, on top
            c = cmap((xi2[r] - lo) / (hi - lo))
            for a, b in gripper_segments(ranking.poses[r], spec, scale):
                ax.plot(*np.stack([a, b]).T, color=c, lw=1.6 if r == 0 else 0.9)
            ax.text(*ranking.grasps.point[r], f" {r + 1}", fontsize=8, color="k")
        equal_axes(ax, np.concatenate([mesh.vertices, ranking.poses[:, :3, 3]]), view=view)
        ax.set_title(f"view {j + 1} (elevation {view[0]:.0f}°, azimuth {view[1]:.0f}°)", fontsize=9)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=fig.axes, shrink=0.7, label="ξ̂2 (predicted lift stability)")
    fig.suptitle(f"{ranking.task}: the top {len(ranking)} by {by} (labels: rank; the best drawn thicker)")
    return save_png(fig, path)


def session_picture(s, path: str | Path) -> Path:
    """The object's mesh (input frame) with every tried grasp's point and approach, coloured by score."""
    plt = pyplot()
    mesh = s.mesh.copy()
    mesh.apply_transform(s.frame)
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(111, projection="3d", computed_zorder=False)  # the grasps drawn over the mesh
    ax.plot_trisurf(*mesh.vertices.T, triangles=mesh.faces, color=(0.8, 0.8, 0.85), alpha=0.2, linewidth=0)
    trials = s.member_trials(0)
    if trials:
        P = np.array([t["point"] for t in trials])
        N = np.array([t["normal"] for t in trials])
        sc = np.array([t["score"] for t in trials])
        L = 0.15 * float(np.ptp(mesh.vertices, axis=0).max())
        for p, n in zip(P, N):
            ax.plot(*np.stack([p, p + L * n]).T, color="0.3", lw=0.8)
        h = ax.scatter(
            *P.T, c=sc, cmap="RdYlGn", vmin=0, vmax=4, s=70, edgecolors="k", linewidths=0.6, depthshade=False
        )
        fig.colorbar(h, ax=ax, shrink=0.7, label="score (0 no plan … 4 success)")
        for k, p in enumerate(P):
            ax.text(*p, f" {k + 1}", fontsize=7)
    equal_axes(ax, mesh.vertices)
    ax.set_title(f"{s.state['task']} with {s.members[0].method}: {len(trials)} trials (labels: trial number)")
    return save_png(fig, path)
