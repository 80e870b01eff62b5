"""docs/figures/depth_conventions.png: the depth input's conventions (bakgrasp.pinhole), drawn.

    python scripts/conventions_figure.py

Left: the image — pixel (u, v) = (column, row) from the top-left, its centre at integer (u, v), 0 (or
non-finite) = no depth.  Right: the side view — the optical frame (x right, y down, z forward), the value
stored is the z-depth along the optical axis, not the distance along the ray; the camera pose maps the
optical frame to the world.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bakgrasp.plotting import pyplot, save_png


def main() -> None:
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.8))
    depth = np.array([[0.62, 0.61, 0.0, 0.60], [0.63, 0.0, 0.0, 0.61], [0.64, 0.63, 0.62, 0.0]])
    for v in range(depth.shape[0]):
        for u in range(depth.shape[1]):
            z = depth[v, u]
            a.add_patch(plt.Rectangle((u - 0.5, v - 0.5), 1, 1, facecolor="0.85" if z else "white", edgecolor="0.4"))
            a.plot(u, v, "k.", ms=5)
            a.text(u, v + 0.28, f"{z:.2f} m" if z else "0 = none", ha="center", fontsize=8)
    a.annotate("", xy=(1.6, -0.9), xytext=(-0.5, -0.9), arrowprops=dict(arrowstyle="->"))
    a.text(1.7, -0.9, "u (column)", va="center")
    a.annotate("", xy=(-0.9, 1.6), xytext=(-0.9, -0.5), arrowprops=dict(arrowstyle="->"))
    a.text(-0.9, 1.75, "v (row)", ha="center", va="top", rotation=90)
    for u in range(depth.shape[1]):
        a.text(u, -0.62, str(u), ha="center", fontsize=8)
    for v in range(depth.shape[0]):
        a.text(-0.62, v, str(v), va="center", fontsize=8)
    a.text(
        1.5,
        2.85,
        "dots: pixel centres — pixel (1, 0) is centred at u = 1, v = 0",
        fontsize=8,
        color="tab:blue",
        ha="center",
        va="top",
    )
    a.set_xlim(-1.2, 3.8)
    a.set_ylim(3.3, -1.3)
    a.set_aspect("equal")
    a.axis("off")
    a.set_title("the image: (u, v) from the top-left, pixel centres at integers;\n16-bit PNG in mm or .npy in m")
    # side view: camera at the origin, z to the right, y down
    P = np.array([0.55, 0.22])  # (z, y) of a point
    b.plot(0, 0, "ks", ms=9)
    b.annotate("", xy=(0.75, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="->", lw=1.6))
    b.text(0.77, 0, "z (forward)", va="center")
    b.annotate("", xy=(0, 0.3), xytext=(0, 0), arrowprops=dict(arrowstyle="->", lw=1.6))
    b.text(-0.02, 0.3, "y (down)", ha="right", va="center")
    b.text(-0.02, -0.03, "x (right) out of the page", ha="right", fontsize=8)
    b.plot(*P, "o", color="tab:red")
    b.plot([0, P[0]], [0, P[1]], ":", color="0.5")
    b.text(
        P[0] / 2,
        P[1] / 2 + 0.02,
        "ray distance (not stored)",
        rotation=np.degrees(np.arctan2(P[1], P[0])),
        fontsize=8,
        color="0.4",
        ha="center",
        va="top",
    )
    b.annotate("", xy=(P[0], -0.06), xytext=(0, -0.06), arrowprops=dict(arrowstyle="<->", color="tab:red"))
    b.text(P[0] / 2, -0.08, "the depth value: z", color="tab:red", ha="center", va="bottom")
    b.plot([P[0], P[0]], [-0.06, P[1]], "--", color="tab:red", lw=0.8)
    b.text(
        0.02,
        0.42,
        "X = (u − cx)·z/fx,  Y = (v − cy)·z/fy,  Z = z\ncamera pose T.json: the 4 × 4 optical frame → world",
        fontsize=9,
    )
    b.set_xlim(-0.25, 0.95)
    b.set_ylim(0.66, -0.2)
    b.set_aspect("equal")
    b.axis("off")
    b.set_title("the optical frame (OpenCV's), seen from the side")
    out = save_png(fig, Path(__file__).resolve().parents[1] / "docs" / "figures" / "depth_conventions.png", dpi=110)
    print(out)


if __name__ == "__main__":
    main()
