"""A free-floating parallel-jaw gripper, generated as URDF from ``conf/gripper/``.

Gripper frame (right-handed): **z** is the approach axis (pointing from the palm towards the object),
**y** the closing axis (the two fingers move towards each other along ±y), **x** the pad width.  The
palm's front face lies in the plane z = 0; the fingers stick out in front of it, z ∈ [0, L_f].
Finger *i* ∈ {0: +y side, 1: −y side} has joint position q ∈ [0, stroke]: q = 0 fully open (inner pad
faces at y = ±opening/2), q = stroke touching the centre line.

The default (``conf/gripper/yumi.yaml``) follows the ABB YuMi smart gripper: rigid plastic fingers,
25 mm stroke per finger (50 mm maximum opening), 20 N maximum gripping force; palm and finger sizes are
approximate measurements of the gripper body (see docs/metrics.md).
"""

from __future__ import annotations

import numpy as np

from ..schema import GripperSpec

# ------------------------------------------------------------------ geometry in the gripper frame


def pad_y(spec: GripperSpec, finger: int, q: np.ndarray | float) -> np.ndarray:
    """y of finger ``finger``'s inner pad face at joint position q."""
    sign = 1.0 if finger == 0 else -1.0
    return sign * (spec.opening / 2.0 - np.asarray(q, dtype=np.float64))


def pad_grid(spec: GripperSpec, nx: int = 3, nz: int = 5) -> np.ndarray:
    """(x, z) sample points [nx·nz, 2] on a finger's inner pad face (inset 1 mm from the edges)."""
    xs = np.linspace(-spec.finger_width / 2 + 1e-3, spec.finger_width / 2 - 1e-3, nx)
    zs = np.linspace(1e-3, spec.finger_length - 1e-3, nz)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    return np.stack([X.ravel(), Z.ravel()], axis=1)


# ------------------------------------------------------------------ URDF


def urdf(spec: GripperSpec) -> str:
    """URDF text: palm (base link) and two prismatic fingers with limits, effort and velocity."""

    def box(
        name: str,
        size: tuple[float, float, float],
        xyz: tuple[float, float, float],
        mass: float,
        inertial_at_origin: bool = False,
    ) -> str:
        sx, sy, sz = size
        ixx = mass * (sy**2 + sz**2) / 12
        iyy = mass * (sx**2 + sz**2) / 12
        izz = mass * (sx**2 + sy**2) / 12
        geo = f'<geometry><box size="{sx:.6f} {sy:.6f} {sz:.6f}"/></geometry>'
        org = f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="0 0 0"/>'
        iorg = '<origin xyz="0 0 0" rpy="0 0 0"/>' if inertial_at_origin else org
        return (
            f'  <link name="{name}">\n'
            f'    <inertial>{iorg}<mass value="{mass:.6f}"/>'
            f'<inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/></inertial>\n'
            f"    <visual>{org}{geo}</visual>\n"
            f"    <collision>{org}{geo}</collision>\n"
            f"  </link>\n"
        )

    ft = spec.finger_thickness
    finger_size = (spec.finger_width, ft, spec.finger_length)
    parts = [
        f'<?xml version="1.0"?>\n<robot name="{spec.name}">\n',
        # the base's inertial frame at the link origin: PyBullet places a base by its inertial frame
        box(
            "palm",
            (spec.palm_height, spec.palm_width, spec.palm_depth),
            (0, 0, -spec.palm_depth / 2),
            spec.palm_mass,
            inertial_at_origin=True,
        ),
    ]
    for i, sign in ((0, 1.0), (1, -1.0)):
        # the finger link's origin sits at its inner pad face when open; the box extends outwards
        y0 = sign * spec.opening / 2
        parts.append(box(f"finger_{i}", finger_size, (0, sign * ft / 2, spec.finger_length / 2), spec.finger_mass))
        parts.append(
            f'  <joint name="finger_{i}_joint" type="prismatic">\n'
            f'    <parent link="palm"/><child link="finger_{i}"/>\n'
            f'    <origin xyz="0 {y0:.6f} 0" rpy="0 0 0"/><axis xyz="0 {-sign:.0f} 0"/>\n'
            f'    <limit lower="0" upper="{spec.stroke:.6f}" effort="{spec.max_force:.3f}" '
            f'velocity="{spec.max_velocity:.3f}"/>\n'
            f"  </joint>\n"
        )
    parts.append("</robot>\n")
    return "".join(parts)
