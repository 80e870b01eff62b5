"""Physics-stepping closing in PyBullet: the reference the kinematic fast path is checked against.

Per grasp, with the gripper URDF as a dynamic multibody and the object static:

1. **approach** by conservative advancement on PyBullet's collision queries: with the fingers open, the
   gripper is placed at palm offset s on the approach line; ``getClosestPoints`` gives the gap g to the
   object, and s decreases by g (a safe step: nothing is nearer than g in any direction; at least
   0.5 mm so a feature grazing the side is slid past) until a touching contact faces the motion (or
   the gripper penetrates by more than 1 mm).  Blocked more than a finger length (+ ``block_tol``) short of p:
   **collision**.
2. **back off** by d;
3. **close**: the palm is held by a fixed constraint, both finger joints are driven towards the limit
   by position motors (force ``max_force``, speed ``max_velocity``) and the world is stepped until both
   joints stall (speed < 1 mm/s) or reach the limit;
4. **outcome** from ``getContactPoints`` per finger link, counting pad contacts only: the object's surface
   faces the closing finger (within 60°) and the contact carries a normal force above ``min_force`` (the
   stalled motor presses with up to ``max_force``; a fingertip grazing a ridge as it reaches its limit
   does not); contact points are the points on the object.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..grasp import Grasps, gripper_rotation
from ..schema import GripperSpec
from .gripper import pad_y, urdf
from .kinematic import COLLISION, GRASP, NO_CONTACT, ONE_FINGER, ClosingResult
from .world import SimWorld


def _quat(R: np.ndarray) -> list[float]:
    return Rotation.from_matrix(R).as_quat().tolist()  # x, y, z, w as PyBullet wants


def close_physics(
    world: SimWorld,
    spec: GripperSpec,
    grasps: np.ndarray,
    radius: float,
    block_tol: float = 0.005,
    max_steps: int = 480,
    dt: float = 1.0 / 240.0,
    min_force: float = 0.5,
) -> ClosingResult:
    p, cid = world.p, world.cid
    gid = world.gripper(urdf(spec))
    body = world.body
    N = len(grasps)
    K = 8  # contact slots per finger
    outcome = np.zeros(N, dtype=np.int8)
    q = np.zeros((N, 2))
    s_f_all = np.zeros(N)
    cpts = np.full((N, 2, K, 3), np.nan)
    cnrm = np.full((N, 2, K, 3), np.nan)
    mask = np.zeros((N, 2, K), dtype=bool)
    G = Grasps.from_array(grasps)
    R_all = gripper_rotation(G.normal, G.roll)
    p.setTimeStep(dt, physicsClientId=cid)
    p.setGravity(0, 0, 0, physicsClientId=cid)
    for j in range(2):
        p.changeDynamics(gid, j, lateralFriction=spec.friction, physicsClientId=cid)
    for link in (-1, 0, 1):  # Bullet's default margins inflate shapes by ~1 mm: compare like with like
        p.changeDynamics(gid, link, collisionMargin=1e-4, physicsClientId=cid)
    p.changeDynamics(body, -1, collisionMargin=1e-4, physicsClientId=cid)
    for i in range(N):
        pt, n, d = G.point[i], G.unit_normals()[i], G.standoff[i]
        quat = _quat(R_all[i])

        def place(s: float, pt=pt, n=n, quat=quat) -> None:
            p.resetBasePositionAndOrientation(gid, (pt + n * s).tolist(), quat, physicsClientId=cid)
            for j in range(2):
                p.resetJointState(gid, j, 0.0, 0.0, physicsClientId=cid)

        s = 2.0 * radius + spec.finger_length + 0.01
        approach = R_all[i][:, 2]
        for _ in range(400):
            place(s)
            gap, blocking = 0.5, False
            for link in (-1, 0, 1):  # per link: without linkIndexA PyBullet reports the base only
                for c in p.getClosestPoints(gid, body, 0.5, linkIndexA=link, physicsClientId=cid):
                    gap = min(gap, c[8])
                    # the object's normal (on B, towards the gripper) against the motion: it is in the way
                    if c[8] < 1e-4 and float(np.dot(c[7], approach)) < -0.3:
                        blocking = True
            if blocking or gap < -1e-3:
                break
            s -= max(gap, 5e-4)  # conservative advancement; slide past features that only graze the side
        if s > spec.finger_length + block_tol:
            outcome[i] = COLLISION
            continue
        s_f = s + d
        s_f_all[i] = s_f
        place(s_f)
        pos = (pt + n * s_f).tolist()
        cons = p.createConstraint(
            gid, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos, childFrameOrientation=quat, physicsClientId=cid
        )
        p.changeConstraint(cons, pos, quat, maxForce=1e4, physicsClientId=cid)
        for j in range(2):
            p.setJointMotorControl2(
                gid,
                j,
                p.POSITION_CONTROL,
                targetPosition=spec.stroke,
                force=spec.max_force,
                maxVelocity=spec.max_velocity,
                physicsClientId=cid,
            )
        still = 0
        for _ in range(max_steps):
            p.stepSimulation(physicsClientId=cid)
            st = p.getJointStates(gid, [0, 1], physicsClientId=cid)
            at_limit = all(x[0] >= spec.stroke - 1e-4 for x in st)
            if at_limit or all(abs(x[1]) < 1e-3 for x in st):
                still += 1
                if still >= 5 or at_limit:
                    break
            else:
                still = 0
        st = p.getJointStates(gid, [0, 1], physicsClientId=cid)
        q[i] = [min(max(x[0], 0.0), spec.stroke) for x in st]
        touched = []
        for f in range(2):
            # pad contacts only: the object's surface must face the closing finger (a fingertip resting on
            # a face parallel to the closing direction is not a grasp contact)
            close_dir = -np.sign(float(pad_y(spec, f, 0.0))) * R_all[i][:, 1]
            cs = [
                c
                for c in p.getContactPoints(gid, body, f, -1, physicsClientId=cid)
                if c[8] < 1e-3
                and float(np.dot(c[7], close_dir)) < -0.5  # normal on B: object → finger
                and c[9] > min_force
            ]  # it carries load: a graze at the end of the stroke does not
            touched.append(bool(cs))
            for k, c in enumerate(cs[:K]):
                cpts[i, f, k] = c[6]  # on the object
                cnrm[i, f, k] = np.asarray(c[7])  # contact normal on B points B→A: outward of the object
                mask[i, f, k] = True
        outcome[i] = GRASP if all(touched) else ONE_FINGER if any(touched) else NO_CONTACT
        for j in range(2):
            p.setJointMotorControl2(gid, j, p.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=cid)
        p.removeConstraint(cons, physicsClientId=cid)
    # park the gripper far away so it cannot touch the next object
    p.resetBasePositionAndOrientation(gid, [100.0, 100.0, 100.0], [0, 0, 0, 1], physicsClientId=cid)
    return ClosingResult(outcome, q, s_f_all, cpts, cnrm, mask)
