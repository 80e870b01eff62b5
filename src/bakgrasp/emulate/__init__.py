"""Hardware-emulated task-oriented grasping (paper Sec. 4.2–4.4): an emulated YuMi-like cell in PyBullet.

* :mod:`.eod`        — the 10 everyday objects as novel instances with hidden physical truth;
* the Kinect-like depth camera (intrinsics, rendering, noise) is :mod:`bakgrasp.sim.camera`;
* perception (table plane, object cluster, mesh, frame, voxels, candidates, CNN scores) is the planner's:
  :mod:`bakgrasp.planner.perception`;
* :mod:`.cell`       — table + 7-DoF arm + gripper; planning (IK + collisions) and execution → 0–4 score;
* :mod:`.experiments`— the top-10 table and the BO runs (se, phi, bak, random);
* :mod:`.report`     — the experiments' summaries, figures and snapshots.
"""
