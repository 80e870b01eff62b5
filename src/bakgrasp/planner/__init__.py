"""What a robot uses: the grasp planner and ask/tell BO-BAK sessions (``bakgrasp`` on the command line).

* :mod:`.planner` — :class:`Planner` (a trained TOG-CNN + perception): ``rank(observation, task)``;
* :mod:`.session` — :class:`GraspSession`: ask for a grasp, execute it, tell its 0–4 score, persisted;
* :mod:`.observation` — meshes, point clouds, depth images (with intrinsics and camera pose), checked;
* :mod:`.perception` — open3d segmentation, height-field reconstruction, voxels, candidate checks;
* :mod:`.ranking` — the paper's choice of grasps from the scores;
* :mod:`.depth` — pinhole back-projection.
"""

from .observation import CloudObservation, DepthObservation, MeshObservation, observe
from .planner import Planner, Ranking
from .session import GraspSession, Proposal

__all__ = [
    "Planner",
    "Ranking",
    "GraspSession",
    "Proposal",
    "MeshObservation",
    "CloudObservation",
    "DepthObservation",
    "observe",
]
