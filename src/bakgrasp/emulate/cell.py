"""The emulated robot cell: table, a 7-DoF arm carrying the parallel gripper, the true object; planning and
execution of one grasp, scored like the paper's robot trials.

World frame: z up, the table top is the plane z = 0 (a static box), the arm's base stands on it at
``arm_base``.  The arm is the KUKA LBR iiwa 7 R800 of ``pybullet_data`` (7 revolute joints with their
limits, no hand of its own) standing in for one YuMi arm; the YuMi-like gripper of ``conf/gripper/``
(:mod:`bakgrasp.sim.gripper`) is mounted on its flange, ``mount`` metres out along the flange axis.

**Planning** (the perceived scene: table + the *reconstructed* mesh): the waypoints are pre-grasp (palm
``pregrasp`` back along the approach axis), ``approach_steps`` poses down to the grasp pose, then
``lift_steps`` poses up to ``lift`` above it.  Each waypoint needs an inverse-kinematics solution
(PyBullet's damped least squares with the joint limits, seeded from the previous waypoint, restarted
from the turned home pose and a few fixed random configurations) that reaches
the pose within 3 mm / 3°, a joint step from the previous one below 1 rad, no arm link or gripper link in
collision with the table, and no arm link in collision with the object.  The plan fraction is the share
of waypoints reached before the first failure; a failed plan scores ``0.99 × fraction`` (No plan).

**Execution** (the *true* object: a convex decomposition on its mesh for contacts, :mod:`.decompose`;
hidden mass, friction and centre of mass): the gripper, held by a force-limited constraint that follows
the planned Cartesian path (the arm is kinematic: its path was checked in planning), moves pre-grasp →
grasp, closes both fingers with the gripper's force limit until they stall, lifts, and holds.  Score (paper Sec. 4.3):

**Guarded approach** (``guard``, off by default: the paper's YuMi had no force-torque or tactile sensing,
Sec. 4.3): the approach stops where the gripper first touches the object or the
table, and the fingers close from there.  A robot's final approach can be a guarded move, slow enough that the
touch does not shove the object; here each step goes at most the gap Bullet reports (margins included), so
the touch pushes nothing.  It matters at the smallest standoff: d = 0 means "closing where the approach
first touched" in the dataset (:mod:`bakgrasp.sim.kinematic`), but the cell's contact shapes (plus
Bullet's margin) may stand proud of the mesh the dataset touched — V-HACD's did, by a few millimetres — so
an unguarded gripper starts closing inside them and pushes the object away (the agreement ladder measured
2.4 mm and 16 of 19 pushed, ``reports/emulate_fidelity/start_contacts.json``).  The guard stops at the
contact shapes' surface.  ``Attempt.short`` records how far short of the planned pose the approach
stopped, ``Attempt.pushed`` how far the object moved meanwhile.

**Coupled fingers** (``coupled_fingers``): one servo moves both fingers of a parallel gripper (the YuMi's
does), so q_1 = q_0: finger 0 is driven and finger 1 servoed to its position before every step
(:meth:`Cell._step`, stiff: :data:`COUPLING_FORCE`).  The first finger to touch an off-centre object pushes
it to the middle while the other comes on; independent fingers would end wherever each stalls.
``Attempt.closed`` records the fingers' positions at the end of closing.

====  ==============  ====================================================================
0–.99 No plan         planning failed (fraction of the plan that succeeded)
1     No lift         not grasped: both fingers were not on the object when closing ended (and
                      it never rose ``rise`` metres)
2     Lift failed     grasped, but it never rose, or it slipped or dropped before the end of
                      the hold (less than half the lift up, or not held by both fingers)
3     Wrong grasp     held, but a finger contact lies on a part unsuitable for the task
4     Success         held on suitable parts only
====  ==============  ====================================================================

Sim-to-real dials (``conf/emulate/``): the fingers' friction falls with the standoff,
``μ_finger = μ_0 · (1 − standoff_slip · d / d_max)`` (grasps held by the fingertips slip, as the paper
saw), and the table — absent from the training data — is here.

**Pad torsion** (:func:`pad_torsion`): a real pad touches the object over a patch, which resists twisting
about the pad normal; a point contact does not.  Each pad's patch is a disc of radius
``a = pad_patch_radius`` with uniform pressure, so Coulomb friction holds a torque up to
``τ = ∫ μ p r dA = (2/3) μ a N`` per pad (N its normal force).  Bullet's torsional ("spinning") friction
limits the twist of a contact to ``σ N`` with ``σ = s_pad μ_obj + s_obj μ_pad`` (measured in PyBullet
3.2.7: the limit scales with the pad's whole normal force, whatever its number of contact points), so the
pads get ``s_pad = (2/3) a μ_pad`` and the object ``s_obj = 0``: ``σ = (2/3) a μ``, μ = μ_pad μ_obj
(Bullet's product rule).  Checked against the analytic torque on a sphere clamped at a known force
(tests/emulate/test_cell.py).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh
from scipy.spatial.transform import Rotation

from .. import catalog
from ..grasp import Grasps
from ..io import atomic_open
from ..schema import CellSettings, GripperSpec
from ..sim.camera import CameraSettings, render
from ..sim.gripper import urdf
from ..sim.simulate import part_lookup
from ..sim.world import BulletClient
from .decompose import decompose
from .eod import Physics
from .motion import ArmPlanner

NO_LIFT, LIFT_FAILED, WRONG_GRASP, SUCCESS = 1.0, 2.0, 3.0, 4.0


def pad_torsion(mu: float, patch_radius: float, normal_force: float) -> float:
    """The largest torque about its normal a pad holds: (2/3) μ a N (a uniform-pressure disc of radius a)."""
    return 2.0 / 3.0 * mu * patch_radius * normal_force


def set_pad_friction(p, cid: int, body: int, links, mu_pad: float, patch_radius: float) -> None:
    """Lateral friction μ_pad and the torsional coefficient that makes Bullet's twist limit
    (s_pad μ_obj + s_obj μ_pad) N equal :func:`pad_torsion` for objects with s_obj = 0 (module docstring)."""
    for link in links:
        p.changeDynamics(
            body,
            link,
            lateralFriction=mu_pad,
            spinningFriction=pad_torsion(mu_pad, patch_radius, 1.0),
            physicsClientId=cid,
        )


# the snapshot's two views: (turn about the vertical from the depth camera's side, label); their elevation
SNAPSHOT_VIEWS = ((0.0, "from the depth camera's side"), (90.0, "90° round the vertical"))
SNAPSHOT_ELEVATION = 20.0  # degrees above the table

GRAVITY = (0.0, 0.0, -9.81)
COUPLING_FORCE = 1000.0  # N: the coupled fingers' linkage (finger 1 follows finger 0), rigid beside the grip
SCORE_NAMES = {0: "no plan", 1: "no lift", 2: "lift failed", 3: "wrong grasp", 4: "success"}


@dataclass
class TrueObject:
    name: str
    category: str
    body: int
    vertices: np.ndarray  # object frame
    faces: np.ndarray
    face_part: np.ndarray
    part_names: tuple[str, ...]
    physics: Physics
    pose: tuple[np.ndarray, np.ndarray]  # settled world pose of the object frame (position, quaternion xyzw)
    lookup: object = None
    shapes: tuple[int, int] = (-1, -1)  # (collision, visual) shape ids: the body is re-created from them

    def world_vertices(self) -> np.ndarray:
        R = Rotation.from_quat(self.pose[1]).as_matrix()
        return self.vertices @ R.T + self.pose[0]


@dataclass
class Attempt:
    score: float
    plan_fraction: float
    rise: float = 0.0
    contact_parts: list[str] = field(default_factory=list)
    reason: str = ""
    joints: np.ndarray | None = None  # arm configuration at the grasp waypoint (for snapshots)
    short: float = 0.0  # m the guarded approach stopped short of the planned grasp pose
    pushed: float = 0.0  # m the object moved during the approach
    closed: tuple[float, float] | None = None  # the fingers' joint positions (m) at the end of closing


def judge(
    rose: float,
    held: float,
    fingers: set[int],
    parts: list[str],
    avoid: set[str],
    st: CellSettings,
    joints: np.ndarray | None = None,
    grasped: bool = True,
) -> Attempt:
    """The 1–4 score of an executed (planned) grasp (paper Sec. 4.3, module docstring): from whether both
    fingers held the object when closing ended (``grasped``), its rise at the end of the lift (``rose``)
    and of the hold (``held``), the fingers touching it at the end and the parts under those contacts.
    No lift is "failed to grasp the object"; grasped but not lifted, or slipped, is Lift failed."""
    top = max(rose, held)
    if not grasped and top < st.rise:
        return Attempt(NO_LIFT, 1.0, float(top), reason="not grasped", joints=joints)
    if held < 0.5 * st.lift or set(fingers) != {0, 1}:
        why = "grasped, never rose" if top < st.rise else "slipped or dropped during lift/hold"
        return Attempt(LIFT_FAILED, 1.0, float(held), reason=why, joints=joints)
    bad = sorted(set(parts) & set(avoid))
    if bad:
        return Attempt(
            WRONG_GRASP, 1.0, float(held), list(parts), reason=f"contacts on {', '.join(bad)}", joints=joints
        )
    return Attempt(SUCCESS, 1.0, float(held), list(parts), joints=joints)


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    with atomic_open(path) as f:  # a unique temporary name: concurrent runs may share the cache
        f.writelines(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in vertices)
        f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces)


def pose_matrix(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat).as_matrix()
    T[:3, 3] = pos
    return T


class Cell(BulletClient):
    """One PyBullet client with the table, the arm and the gripper; objects are swapped in and out."""

    def __init__(self, spec: GripperSpec, st: CellSettings, cache: str | os.PathLike, max_standoff: float):
        super().__init__()
        p, cid = self.p, self.cid
        self.spec, self.st = spec, st
        self.max_standoff = float(max_standoff)  # the slip model's d_max (the grasp space's largest standoff)
        self.cache = Path(cache)
        self.cache.mkdir(parents=True, exist_ok=True)
        p.setGravity(*GRAVITY, physicsClientId=cid)
        p.setTimeStep(st.dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(numSolverIterations=80, deterministicOverlappingPairs=1, physicsClientId=cid)
        hx, hy = st.table_size[0] / 2, st.table_size[1] / 2
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, 0.02], physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[hx, hy, 0.02], rgbaColor=[0.55, 0.4, 0.3, 1], physicsClientId=cid
        )
        self.table = p.createMultiBody(0, col, vis, basePosition=[0, 0, -0.02], physicsClientId=cid)
        p.changeDynamics(self.table, -1, lateralFriction=st.table_friction, physicsClientId=cid)
        self.arm = p.loadURDF(
            os.path.join(pybullet_data.getDataPath(), st.arm_urdf),
            basePosition=st.arm_base,
            useFixedBase=True,
            physicsClientId=cid,
        )
        self.joints = [
            j
            for j in range(p.getNumJoints(self.arm, physicsClientId=cid))
            if p.getJointInfo(self.arm, j, physicsClientId=cid)[2] == p.JOINT_REVOLUTE
        ]
        if len(self.joints) != 7:
            raise ValueError(
                f"emulate.cell.arm_urdf={st.arm_urdf}: expected a 7-DoF arm, found {len(self.joints)} revolute joints"
            )
        info = [p.getJointInfo(self.arm, j, physicsClientId=cid) for j in self.joints]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        self.ee = self.joints[-1]
        for link in range(-1, p.getNumJoints(self.arm, physicsClientId=cid)):  # kinematic during execution
            p.setCollisionFilterGroupMask(self.arm, link, 0, 0, physicsClientId=cid)
        self.set_arm(np.asarray(st.arm_home))
        self.gripper_urdf = self.cache / f"{spec.name}.urdf"
        if not self.gripper_urdf.exists():
            with atomic_open(self.gripper_urdf) as f:
                f.write(urdf(spec))
        self.gripper = -1
        self._load_gripper()
        self.obj: TrueObject | None = None
        self.planner = ArmPlanner(self)  # IK and collision checks on the robot model and the perceived scene

    # ------------------------------------------------------------------ scene

    def set_arm(self, q: np.ndarray) -> None:
        for j, v in zip(self.joints, q):
            self.p.resetJointState(self.arm, j, float(v), 0.0, physicsClientId=self.cid)

    def _load_gripper(self) -> None:
        """(Re)create the gripper body, parked: a fresh body carries no contact history."""
        p, cid = self.p, self.cid
        if self.gripper >= 0:
            p.removeBody(self.gripper, physicsClientId=cid)
        self.gripper = p.loadURDF(
            str(self.gripper_urdf), basePosition=[0, 0, 2], useFixedBase=False, physicsClientId=cid
        )
        set_pad_friction(p, cid, self.gripper, (-1, 0, 1), self.st.finger_friction, self.st.pad_patch_radius)
        self._park_gripper()

    def _park_gripper(self) -> None:
        p = self.p
        p.resetBasePositionAndOrientation(self.gripper, [0, 2.0, 1.0], [0, 0, 0, 1], physicsClientId=self.cid)
        p.resetBaseVelocity(self.gripper, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)
        for j in (0, 1):
            p.resetJointState(self.gripper, j, 0.0, 0.0, physicsClientId=self.cid)
            p.setJointMotorControl2(
                self.gripper, j, p.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=self.cid
            )

    def _decomposition(self, name: str, vertices: np.ndarray, faces: np.ndarray) -> tuple[Path, Path]:
        """(exact mesh .obj, convex decomposition .obj: :mod:`.decompose`), cached by mesh content and the
        decomposition's settings."""
        st = self.st
        how = (
            f"{st.decomposition}:{st.coacd_threshold}"
            if st.decomposition == "coacd"
            else f"vhacd:{st.vhacd_resolution}"
        )
        mesh_key = hashlib.sha256(
            np.ascontiguousarray(vertices, np.float64).tobytes() + np.ascontiguousarray(faces, np.int64).tobytes()
        ).hexdigest()[:12]
        exact = self.cache / f"{name}-{mesh_key}.obj"
        hulls = self.cache / f"{name}-{mesh_key}-{hashlib.sha256(how.encode()).hexdigest()[:8]}-hulls.obj"
        if not exact.exists():
            _write_obj(exact, vertices, faces)
        if not hulls.exists():
            decompose(self.p, self.cid, exact, hulls, st.decomposition, st.coacd_threshold, st.vhacd_resolution)
        return exact, hulls

    def load_object(
        self,
        name: str,
        category: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        face_part: np.ndarray,
        part_names: tuple[str, ...],
        physics: Physics,
        rng: np.random.Generator,
        rgba=(0.7, 0.7, 0.7, 1),
        settle_s: float = 3.0,
    ) -> TrueObject:
        """Put the true object on the table: its canonical frame turned by a seeded yaw, dropped from 1 cm
        above the table at a seeded spot near the centre, stepped until it rests."""
        p, cid = self.p, self.cid
        self.remove_object()
        exact, hulls = self._decomposition(name, vertices, faces)
        col = p.createCollisionShape(p.GEOM_MESH, fileName=str(hulls), physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_MESH, fileName=str(exact), rgbaColor=list(rgba), physicsClientId=cid)
        if col < 0 or vis < 0:
            raise RuntimeError(f"PyBullet could not load the shapes of {name} ({hulls})")
        yaw = float(rng.uniform(0, 2 * np.pi))
        R = Rotation.from_euler("z", yaw).as_matrix()
        lowest = float((vertices @ R.T)[:, 2].min())
        xy = rng.uniform(-0.04, 0.04, size=2)
        com = np.asarray(physics.com, dtype=np.float64)
        pos = np.array([xy[0], xy[1], 0.01 - lowest])
        quat = Rotation.from_matrix(R).as_quat()
        body = self._spawn(col, vis, physics, pos, quat)
        for step in range(int(settle_s / self.st.dt)):
            p.stepSimulation(physicsClientId=cid)
            if step > 30:
                v, w = p.getBaseVelocity(body, physicsClientId=cid)
                if np.linalg.norm(v) < 1e-3 and np.linalg.norm(w) < 1e-2:
                    break
        pose = self._object_pose(body, com)
        self.obj = TrueObject(
            name,
            category,
            body,
            np.asarray(vertices),
            np.asarray(faces),
            np.asarray(face_part),
            tuple(part_names),
            physics,
            pose,
            shapes=(col, vis),
        )

        self.obj.lookup = part_lookup(
            trimesh.Trimesh(vertices, faces, process=False), np.asarray(face_part), 20000, seed=0
        )
        self.reset_object()
        return self.obj

    def _set_object_pose(self, body: int, com: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> None:
        R = Rotation.from_quat(quat).as_matrix()
        self.p.resetBasePositionAndOrientation(body, (pos + R @ com).tolist(), quat.tolist(), physicsClientId=self.cid)
        self.p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)

    def _object_pose(self, body: int, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, q = self.p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        R = Rotation.from_quat(q).as_matrix()
        return np.asarray(c) - R @ com, np.asarray(q)

    def _spawn(self, col: int, vis: int, physics: Physics, pos: np.ndarray, quat: np.ndarray) -> int:
        """A body of the true object (hidden mass, friction, CoM) with its object frame at (pos, quat)."""
        p, cid = self.p, self.cid
        com = np.asarray(physics.com, dtype=np.float64)
        # the body's base frame is its inertial frame (the centre of mass); the shapes sit at −com in it
        body = p.createMultiBody(
            physics.mass, col, vis, basePosition=[0, 0, 0], baseInertialFramePosition=com.tolist(), physicsClientId=cid
        )
        self._set_object_pose(body, com, pos, quat)
        p.changeDynamics(
            body, -1, lateralFriction=physics.friction, spinningFriction=0.0, rollingFriction=1e-4, physicsClientId=cid
        )  # torsion at the pads comes from the pads' patch (pad_torsion)
        return body

    def placed(self, offset: tuple[float, float, float] | None) -> tuple[np.ndarray, np.ndarray]:
        """The settled pose moved by ``offset`` = (dx, dy, dyaw): turned by dyaw about the vertical through
        the centre of mass, then shifted — the operator putting the object back (:mod:`.study`)."""
        pos, quat = self.obj.pose
        if offset is None or not any(offset):
            return pos, quat
        dx, dy, dyaw = offset
        Rz = Rotation.from_euler("z", dyaw)
        R = Rotation.from_quat(quat)
        c = pos + R.apply(self.obj.physics.com)  # the centre of mass stays on its vertical
        new_R = Rz * R
        new_pos = c + np.array([dx, dy, 0.0]) - new_R.apply(self.obj.physics.com)
        return new_pos, new_R.as_quat()

    def reset_object(self, offset: tuple[float, float, float] | None = None) -> None:
        """The object back at its settled pose (moved by ``offset``, :meth:`placed`) as a fresh body, and a
        fresh gripper: Bullet warm-starts contacts from the bodies' history, so re-created bodies make every
        execution a function of its grasp and placement alone (the order of executions does not matter;
        tested)."""
        o = self.obj
        self.p.removeBody(o.body, physicsClientId=self.cid)
        o.body = self._spawn(*o.shapes, o.physics, *self.placed(offset))
        self._load_gripper()

    def remove_object(self) -> None:
        if self.obj is not None:
            self.p.removeBody(self.obj.body, physicsClientId=self.cid)
            self.obj = None
        self.planner.set_planning_mesh(None)

    # ------------------------------------------------------------------ grasp geometry

    def grasp_pose(self, grasp: np.ndarray, palm_offset: float) -> tuple[np.ndarray, np.ndarray]:
        """(palm origin [3], rotation [3,3]) of a world-frame grasp (p, n, ψ, d) at palm offset s_f."""
        T = Grasps.from_array(grasp).poses(palm_offset)[0]
        return T[:3, 3], T[:3, :3]

    def _place_gripper(self, pos: np.ndarray, R: np.ndarray, q: float = 0.0) -> None:
        p, cid = self.p, self.cid
        p.resetBasePositionAndOrientation(
            self.gripper, pos.tolist(), Rotation.from_matrix(R).as_quat().tolist(), physicsClientId=cid
        )
        p.resetBaseVelocity(self.gripper, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for j in (0, 1):
            p.resetJointState(self.gripper, j, q, 0.0, physicsClientId=cid)

    # ------------------------------------------------------------------ execution

    def _finger_contacts(self) -> list[tuple[int, np.ndarray]]:
        """(finger, point on the object in world coordinates) of every finger–object contact now."""
        out = []
        for f in (0, 1):
            for c in self.p.getContactPoints(self.gripper, self.obj.body, f, -1, physicsClientId=self.cid):
                out.append((f, np.asarray(c[6])))
        return out

    @contextlib.contextmanager
    def alone(self):
        """The gripper by itself (the agreement ladder's physics rung, :mod:`.ladder`): the table far below
        (not a collision filter — Bullet keys those by body ids, which it reuses) and no gravity, so the
        object floats where it rests until :meth:`execute` turns gravity on after closing; both restored."""
        p, cid = self.p, self.cid
        table = p.getBasePositionAndOrientation(self.table, physicsClientId=cid)
        p.resetBasePositionAndOrientation(self.table, [0.0, 0.0, -50.0], table[1], physicsClientId=cid)
        p.setGravity(0, 0, 0, physicsClientId=cid)
        try:
            yield
        finally:
            p.setGravity(*GRAVITY, physicsClientId=cid)
            p.resetBasePositionAndOrientation(self.table, *table, physicsClientId=cid)

    def execute(
        self,
        grasp: np.ndarray,
        palm_offset: float,
        task: str,
        offset: tuple[float, float, float] | None = None,
        alone: bool = False,
    ) -> Attempt:
        """Plan, then run the grasp on the true object (re-placed by ``offset``, :meth:`placed`; the plan
        is made on the scene as perceived); the paper's 0–4 score (module docstring).  ``alone``: the
        gripper by itself (the agreement ladder's physics rung, :mod:`.ladder`) — no plan (the arm is not
        consulted), the table out of the gripper's and the object's way, and the object weightless until
        the fingers have closed, as the dataset simulator's approach and closing are."""
        if self.obj is None:
            raise RuntimeError("Cell.execute: no object loaded")
        if alone:
            with self.alone():
                return self._run(grasp, palm_offset, task, offset, (1.0, "", None))
        return self._run(grasp, palm_offset, task, offset, self.planner.plan(grasp, palm_offset))

    def _run(
        self,
        grasp: np.ndarray,
        palm_offset: float,
        task: str,
        offset: tuple[float, float, float] | None,
        plan: tuple[float, str, np.ndarray | None],
    ) -> Attempt:
        """:meth:`execute` after planning (``plan``: fraction, why, joints at the grasp)."""
        frac, why, q_grasp = plan
        if frac < 1.0:
            return Attempt(score=round(0.99 * frac, 4), plan_fraction=frac, reason=why, joints=q_grasp)
        p, cid, st, spec = self.p, self.cid, self.st, self.spec
        self.reset_object(offset)
        wps = self.planner.waypoints(grasp, palm_offset)
        pre, grasp_pos = wps[0][0], wps[st.approach_steps][0]
        R = wps[0][1]
        quat = Rotation.from_matrix(R).as_quat().tolist()
        d = float(Grasps.from_array(grasp).standoff[0])
        mu = st.finger_friction * max(0.05, 1.0 - st.standoff_slip * d / self.max_standoff)
        set_pad_friction(p, cid, self.gripper, (0, 1), mu, st.pad_patch_radius)
        self._place_gripper(pre, R)
        cons = p.createConstraint(
            self.gripper,
            -1,
            -1,
            -1,
            p.JOINT_FIXED,
            [0, 0, 0],
            [0, 0, 0],
            pre.tolist(),
            childFrameOrientation=quat,
            physicsClientId=cid,
        )
        try:
            x0 = self._object_pose(self.obj.body, self.obj.physics.com)[0]
            z0 = x0[2]
            self._drive(p.POSITION_CONTROL, targetPosition=0.0, force=spec.max_force)
            at = self._move(cons, quat, pre, grasp_pos, st.approach_s, guard=st.guard)
            pushed = float(np.linalg.norm(self._object_pose(self.obj.body, self.obj.physics.com)[0] - x0))
            closed, grasped = self._close()
            p.setGravity(*GRAVITY, physicsClientId=cid)  # on again after closing when alone
            top = at + np.array([0.0, 0.0, st.lift])
            self._move(cons, quat, at, top, st.lift_s)
            rose = self._object_pose(self.obj.body, self.obj.physics.com)[0][2] - z0
            self._move(cons, quat, top, top, st.hold_s)
            held = self._object_pose(self.obj.body, self.obj.physics.com)[0][2] - z0
            contacts = self._finger_contacts()
            fingers = {f for f, _ in contacts}
            parts = self.contact_parts(np.stack([c for _, c in contacts])) if contacts else []
        finally:
            p.removeConstraint(cons, physicsClientId=cid)
            self._park_gripper()
            self.reset_object()
        bad = set(catalog.get(self.obj.category).avoid[task])
        out = judge(rose, held, fingers, parts, bad, st, q_grasp, grasped)
        out.short, out.pushed = round(float(np.linalg.norm(grasp_pos - at)), 6), round(pushed, 6)
        out.closed = closed
        return out

    def _drive(self, mode: int, **command) -> None:
        """The fingers' motor command: both fingers' (independent), or finger 0's with finger 1 following
        it (``coupled_fingers``: one servo and a linkage, :meth:`_step`)."""
        p, cid = self.p, self.cid
        for j in (0,) if self.st.coupled_fingers else (0, 1):
            p.setJointMotorControl2(self.gripper, j, mode, physicsClientId=cid, **command)

    def _step(self) -> None:
        """One physics step of an execution; with ``coupled_fingers`` finger 1 is first servoed to finger
        0's position, stiffly (:data:`COUPLING_FORCE`), so q_1 = q_0 up to one step's travel."""
        p, cid = self.p, self.cid
        if self.st.coupled_fingers:
            q0 = p.getJointState(self.gripper, 0, physicsClientId=cid)[0]
            p.setJointMotorControl2(
                self.gripper,
                1,
                p.POSITION_CONTROL,
                targetPosition=q0,
                force=COUPLING_FORCE,
                positionGain=1.0,
                physicsClientId=cid,
            )
        p.stepSimulation(physicsClientId=cid)

    def _close(self) -> tuple[tuple[float, float], bool]:
        """Force-limited closing — full speed until blocked, then the full gripping force — until the
        fingers stall or reach the stroke (at most ``close_s``): (their positions, both on the object)."""
        p, cid, st, spec = self.p, self.cid, self.st, self.spec
        self._drive(p.VELOCITY_CONTROL, targetVelocity=spec.max_velocity, force=spec.max_force)
        still = 0
        for k in range(int(st.close_s / st.dt)):
            self._step()
            js = p.getJointStates(self.gripper, [0, 1], physicsClientId=cid)
            if k * st.dt > 0.15 and all(abs(x[1]) < 1e-3 for x in js) or all(x[0] >= spec.stroke - 1e-4 for x in js):
                still += 1
                if still >= 10:
                    break
            else:
                still = 0
        closed = tuple(round(float(x[0]), 6) for x in js)
        return closed, {f for f, _ in self._finger_contacts()} == {0, 1}

    def _move(
        self, cons: int, quat: list, a: np.ndarray, b: np.ndarray, seconds: float, guard: bool = False
    ) -> np.ndarray:
        """Move the held gripper from ``a`` to ``b`` in ``seconds``; with ``guard``, stop where it first
        touches the object or the table and hold there (the guarded approach, module docstring).  Returns
        where the move ended."""
        p, cid, st = self.p, self.cid, self.st
        n = max(1, int(seconds / st.dt))
        last = a
        for k in range(1, n + 1):
            target = a + (b - a) * k / n
            step = float(np.linalg.norm(target - last))
            gap = self._gap(step) if guard else np.inf
            if gap < step:  # it would touch within this step: go only the gap (no body is nearer) and stop
                target = last + (target - last) * max(gap, 0.0) / step
            p.changeConstraint(cons, target.tolist(), quat, maxForce=st.constraint_force, physicsClientId=cid)
            self._step()
            if gap < step:
                return target
            last = target
        return b

    def _gap(self, within: float) -> float:
        """The gripper's distance (m, Bullet's, margins included) to the object or the table, ∞ if farther
        than ``within``."""
        p, cid = self.p, self.cid
        pts = [
            c[8]
            for body in (self.obj.body, self.table)
            for c in p.getClosestPoints(self.gripper, body, within, physicsClientId=cid)
        ]
        return float(min(pts, default=np.inf))

    def contact_parts(self, world_points: np.ndarray) -> list[str]:
        """Names of the true parts under world points on the object, taken relative to where it is now."""
        o = self.obj
        now = self._object_pose(o.body, o.physics.com)
        T = pose_matrix(*now)
        local = (world_points - T[:3, 3]) @ T[:3, :3]
        ids = o.lookup(local)
        return sorted({o.part_names[i] for i in ids if i >= 0})

    # ------------------------------------------------------------------ pictures

    def snapshot(
        self, cam: CameraSettings, grasp: np.ndarray, palm_offset: float, q_arm: np.ndarray | None, q_fingers: float
    ) -> np.ndarray:
        """RGB image [H, 2W, 3] of the arm and the gripper at the grasp pose on the resting object, 0.45 m from
        the grasp point and 20° above the table (the arm comes from above, so a low view shows the fingers on the
        object): from ``cam``'s side (left) and from 90° round the vertical (right) — :data:`SNAPSHOT_VIEWS`."""
        pos, R = self.grasp_pose(grasp, palm_offset)
        side = (np.asarray(cam.eye) - np.asarray(cam.target))[:2]
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0])
        point = Grasps.from_array(grasp).point[0]
        if q_arm is not None:
            self.set_arm(q_arm)
        self._place_gripper(pos, R, q_fingers)
        images = []
        low = np.radians(SNAPSHOT_ELEVATION)
        for turn, _ in SNAPSHOT_VIEWS:
            v = Rotation.from_euler("z", turn, degrees=True).apply([*(side * np.cos(low)), np.sin(low)])
            eye = point + 0.45 * v
            c = cam.replace(eye=tuple(float(x) for x in eye), target=tuple(float(x) for x in point), near=0.2)
            images.append(render(self.p, self.cid, c, rgb=True)[1])
        self.set_arm(np.asarray(self.st.arm_home))
        self._park_gripper()
        return np.concatenate(images, axis=1)
