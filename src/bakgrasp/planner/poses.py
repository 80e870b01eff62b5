"""Poses as robots consume them: geometry_msgs/PoseStamped's fields, and the pre-grasp along the approach.

A gripper pose T [4, 4] (:meth:`bakgrasp.grasp.Grasps.poses`: columns x_g, y_g, z_g = the approach into the
object, and the palm front) in an input frame whose units are ``scale`` times metres (a mesh in mm: 1000)
becomes ``{"header": {"frame_id"}, "pose": {"position": {x, y, z}, "orientation": {x, y, z, w}}}`` with
the position in metres (ROS's unit; the frame's axes unchanged) and the quaternion of R (scipy's, w ≥ 0).
The pre-grasp pose is the same orientation backed off along −z_g by ``distance`` metres: where a motion
planner approaches from before it moves in straight.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation


def pose_stamped(T: np.ndarray, frame_id: str, scale: float = 1.0) -> dict[str, Any]:
    """PoseStamped's fields of a 4 × 4 pose in a frame of ``scale`` units per metre (module docstring)."""
    T = np.asarray(T, dtype=np.float64)
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
    q = -q if q[3] < 0 else q
    p = T[:3, 3] / float(scale)
    return {
        "header": {"frame_id": str(frame_id)},
        "pose": {
            "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
        },
    }


def pre_grasp(T: np.ndarray, distance: float, scale: float = 1.0) -> np.ndarray:
    """The pose backed off ``distance`` metres against its approach axis z_g (in the pose's units)."""
    out = np.array(T, dtype=np.float64)
    out[:3, 3] -= out[:3, 2] * float(distance) * float(scale)
    return out
