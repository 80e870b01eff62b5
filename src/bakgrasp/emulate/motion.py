"""Motion planning in the emulated cell: the arm's inverse kinematics and the collision checks along a
grasp's waypoints (pre-grasp → grasp → lift), on the robot model and the perceived scene only — never the
hidden truth.  :class:`ArmPlanner` works on a :class:`~bakgrasp.emulate.cell.Cell`'s PyBullet client (its
arm, gripper and table); the cell executes what it plans.

Waypoints: the palm pose of the grasp backed off along the approach by ``pregrasp`` in ``approach_steps``
steps, then lifted by ``lift`` in ``lift_steps``.  Each needs an IK solution within ``ik_tol`` /
``ik_angle_tol`` (PyBullet's damped least squares from the previous solution, the home pose turned
towards the target and ``ik_restarts`` fixed random starts), no joint jump above 1 rad, and the arm and
gripper clear of the table (and of the perceived object, when one is set).  The fraction of waypoints
reached is the plan's score (< 1: the paper's No plan, scored 0.99·fraction).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


class ArmPlanner:
    """Plans on one cell's scene, memoised per perceived scene (module docstring)."""

    def __init__(self, cell):
        self.cell = cell
        self.planning_body: int | None = None
        self._plans: dict[tuple, tuple[float, str, np.ndarray | None]] = {}  # plan() memo for this scene

    def set_planning_mesh(self, vertices: np.ndarray | None, faces: np.ndarray | None = None) -> None:
        """The perceived object (world frame) that planning checks the arm against; None removes it."""
        c = self.cell
        p, cid = c.p, c.cid
        self._plans.clear()  # plans are valid for one perceived scene
        if self.planning_body is not None:
            p.removeBody(self.planning_body, physicsClientId=cid)
            self.planning_body = None
        if vertices is None:
            return
        col = p.createCollisionShape(
            p.GEOM_MESH,
            vertices=np.asarray(vertices, np.float64).tolist(),
            indices=np.asarray(faces, np.int32).ravel().tolist(),
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=cid,
        )
        # planning only: it meets nothing during execution (its collision mask is empty)
        self.planning_body = p.createMultiBody(0, col, basePosition=[0, 0, 0], physicsClientId=cid)
        p.setCollisionFilterGroupMask(self.planning_body, -1, 0, 0, physicsClientId=cid)

    def waypoints(self, grasp: np.ndarray, palm_offset: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """(palm position, rotation) of every waypoint of a world-frame grasp (module docstring)."""
        c = self.cell
        st = c.st
        pos, R = c.grasp_pose(grasp, palm_offset)
        back = -R[:, 2]  # out of the object along the approach axis
        out = [(pos + back * st.pregrasp * (1 - k / st.approach_steps), R) for k in range(st.approach_steps + 1)]
        out += [(pos + np.array([0, 0, st.lift * k / st.lift_steps]), R) for k in range(1, st.lift_steps + 1)]
        return out

    def _ik(self, pos: np.ndarray, R: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Joint solution for the palm pose (pos, R) and its (position, angle°) error: PyBullet's damped
        least squares with the joint limits, started from ``seed``, from the home pose turned towards the
        target (base joint at the target's azimuth) and from ``ik_restarts`` random configurations (a fixed
        generator: the same pose always gets the same answer); the first within tolerance, else the best."""
        c = self.cell
        p, cid = c.p, c.cid
        flange = pos - R[:, 2] * c.st.mount
        quat = Rotation.from_matrix(R).as_quat()
        best = (np.asarray(seed), np.inf, np.inf)
        azimuth = np.arctan2(flange[1] - c.st.arm_base[1], flange[0] - c.st.arm_base[0])
        home = np.asarray(c.st.arm_home, dtype=np.float64).copy()
        home[0] = np.clip(azimuth, c.lower[0], c.upper[0])
        starts = [np.asarray(seed, dtype=np.float64), home]
        rng = np.random.default_rng(0)
        for _ in range(c.st.ik_restarts):
            q = 0.8 * rng.uniform(c.lower, c.upper)
            q[0] = np.clip(azimuth + rng.normal(0.0, 0.3), c.lower[0], c.upper[0])
            starts.append(q)
        for start in starts:
            c.set_arm(start)
            for _ in range(6):
                sol = p.calculateInverseKinematics(
                    c.arm,
                    c.ee,
                    flange.tolist(),
                    quat.tolist(),
                    lowerLimits=c.lower.tolist(),
                    upperLimits=c.upper.tolist(),
                    jointRanges=(c.upper - c.lower).tolist(),
                    restPoses=start.tolist(),
                    maxNumIterations=100,
                    residualThreshold=1e-5,
                    physicsClientId=cid,
                )
                q = np.clip(np.asarray(sol[:7]), c.lower, c.upper)
                c.set_arm(q)
            ls = p.getLinkState(c.arm, c.ee, computeForwardKinematics=True, physicsClientId=cid)
            err = float(np.linalg.norm(np.asarray(ls[4]) - flange))
            ang = float(np.degrees((Rotation.from_quat(ls[5]).inv() * Rotation.from_quat(quat)).magnitude()))
            if err + 0.001 * ang < best[1] + 0.001 * best[2]:
                best = (q, err, ang)
            if err <= c.st.ik_tol and ang <= c.st.ik_angle_tol:
                break
        c.set_arm(best[0])
        return best

    def _in_collision(self, pos: np.ndarray, R: np.ndarray) -> str:
        """'' when the arm (as set) and the gripper at (pos, R) are clear, else what collides."""
        c = self.cell
        p, cid = c.p, c.cid
        c._place_gripper(pos, R)
        for link in range(1, p.getNumJoints(c.arm, physicsClientId=cid)):  # link 0 stands on the table
            if p.getClosestPoints(c.arm, c.table, 0.0, linkIndexA=link, physicsClientId=cid):
                return "arm-table"
            if self.planning_body is not None and p.getClosestPoints(
                c.arm, self.planning_body, 0.0, linkIndexA=link, physicsClientId=cid
            ):
                return "arm-object"
        for link in (-1, 0, 1):
            if p.getClosestPoints(c.gripper, c.table, 0.0, linkIndexA=link, physicsClientId=cid):
                return "gripper-table"
        return ""

    def plan(self, grasp: np.ndarray, palm_offset: float) -> tuple[float, str, np.ndarray | None]:
        """(fraction of waypoints reached, why it stopped ('' = complete), arm configuration at the grasp);
        memoised per scene (the experiments ask the planner before they execute, and execute plans again)."""
        key = (*np.round(grasp, 7).tolist(), round(float(palm_offset), 7))
        if key not in self._plans:
            self._plans[key] = self._plan(grasp, palm_offset)
        frac, why, q = self._plans[key]
        return frac, why, None if q is None else q.copy()

    def _plan(self, grasp: np.ndarray, palm_offset: float) -> tuple[float, str, np.ndarray | None]:
        c = self.cell
        wps = self.waypoints(grasp, palm_offset)
        q = np.asarray(c.st.arm_home, dtype=np.float64)
        at_grasp = None
        why = ""
        done = 0
        for k, (pos, R) in enumerate(wps):
            q_new, err, ang = self._ik(pos, R, q)
            if err > c.st.ik_tol or ang > c.st.ik_angle_tol:
                why = f"no IK solution at waypoint {k} ({err * 1000:.1f} mm, {ang:.1f}°)"
                break
            if k > 0 and float(np.abs(q_new - q).max()) > 1.0:
                why = f"joint jump at waypoint {k}"
                break
            hit = self._in_collision(pos, R)
            if hit:
                why = f"{hit} collision at waypoint {k}"
                break
            q = q_new
            done += 1
            if k == c.st.approach_steps:
                at_grasp = q.copy()
        c.set_arm(np.asarray(c.st.arm_home))
        c._park_gripper()
        return done / len(wps), why, at_grasp
