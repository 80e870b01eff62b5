"""The paper's 0–4 scoring on constructed grasps in the emulated cell."""

import numpy as np
import pytest

from bakgrasp.config import defaults
from bakgrasp.emulate.cell import LIFT_FAILED, NO_LIFT, SUCCESS, WRONG_GRASP, judge
from bakgrasp.grasp import Grasps

from .conftest import part_top_grasp


def test_firm_handle_grasp_succeeds_for_pound(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load()
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert a.score == SUCCESS, a
    assert a.contact_parts == ["handle"]
    assert a.rise > 0.05  # lifted and held (the heavy head tilts the hammer about the grasp: its frame rises < 10 cm)


def test_a_firm_handle_grasp_is_wrong_for_handover(hammer_cell):
    """Held on the handle, which a handover must leave free for the receiver: Wrong grasp.  (A head grasp
    cannot be made here: closing across the head, a finger meets the handle where it joins the head.)"""
    cell, rec, load = hammer_cell
    obj = load()
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "handover")
    assert a.score == WRONG_GRASP, a
    assert a.contact_parts == ["handle"]


def test_unreachable_grasp_scores_below_one(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load()
    # no standoff: the fingertips of a top-down grasp on a 3 cm tall handle go through the table
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.0), 0.0, "pound")
    assert 0.0 <= a.score < 1.0 and 0.0 < a.plan_fraction < 1.0
    assert "table" in a.reason
    # from below the table: nothing of the plan is possible
    g = part_top_grasp(obj, rec, "handle", 0.0, 0.02)
    g[2], g[5] = 0.0, -1.0
    assert cell.execute(g, 0.02, "pound").score < 1.0


def test_a_slippery_object_is_grasped_but_not_lifted(hammer_cell):
    """Friction 0.05: the pads close on the handle, then it slips out as the gripper rises — the paper's Lift
    failed ("grasped the object but failed to lift it up"), not No lift ("failed to grasp the object")."""
    cell, rec, load = hammer_cell
    obj = load(friction=0.05)
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert a.score == LIFT_FAILED and a.reason == "grasped, never rose", a
    load()  # the other tests' object


def test_judge_scores_the_papers_outcomes():
    st = defaults().emulate.cell
    # closing ended without both fingers on the object, and it never rose: No lift (failed to grasp it)
    assert judge(0.0, 0.0, set(), [], set(), st, grasped=False).score == NO_LIFT
    assert judge(0.0, 0.0, {0}, [], set(), st, grasped=False).reason == "not grasped"
    # grasped, but it never came up: Lift failed (grasped the object but failed to lift it up)
    assert judge(0.0, 0.0, {0, 1}, ["handle"], {"head"}, st, grasped=True).score == LIFT_FAILED
    # not held by both fingers when closing ended, yet it rose with the gripper: grasped after all
    assert judge(0.1, 0.1, {0, 1}, ["handle"], {"head"}, st, grasped=False).score == SUCCESS
    # rose with the gripper, then slipped out during the hold: Lift failed
    assert judge(0.06, 0.01, {0, 1}, ["handle"], {"head"}, st).score == LIFT_FAILED
    # held by one finger only at the end
    assert judge(0.1, 0.1, {0}, ["handle"], {"head"}, st).score == LIFT_FAILED
    assert judge(0.1, 0.1, {0, 1}, ["head", "handle"], {"head"}, st).score == WRONG_GRASP
    assert judge(0.1, 0.1, {0, 1}, ["handle"], {"head"}, st).score == SUCCESS


def test_an_execution_does_not_depend_on_the_executions_before_it(hammer_cell):
    """Bullet warm-starts contacts from a body's history; the cell re-creates the object and the gripper
    before each execution, so a grasp scores the same, to the last bit, whatever ran before it."""
    cell, rec, load = hammer_cell
    obj = load()
    a = part_top_grasp(obj, rec, "handle", 0.0, 0.02)
    b = part_top_grasp(obj, rec, "head", np.pi / 4, 0.02)
    first = cell.execute(a, 0.02, "pound")
    cell.execute(b, 0.02, "pound")
    cell.execute(b, 0.015, "pound")
    again = cell.execute(a, 0.02, "pound")
    assert (first.score, first.rise, first.contact_parts) == (again.score, again.rise, again.contact_parts)


def _slip_torque(patch_radius: float, mu_pad: float, mu_obj: float, force: float, up_to: float) -> float:
    """The torque about the pads' normal at which a sphere clamped between two pads (``set_pad_friction``,
    the cell's rule) starts to turn (twisted ever harder, to ``up_to``): one contact point per pad, so the lateral
    friction holds
    no torsion."""
    import pybullet as p

    from bakgrasp.emulate.cell import set_pad_friction

    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, 0, physicsClientId=cid)
        obj = p.createMultiBody(
            0.1,
            p.createCollisionShape(p.GEOM_SPHERE, radius=0.015, physicsClientId=cid),
            -1,
            [0, 0, 0],
            physicsClientId=cid,
        )
        pad = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.009, 0.004, 0.02], physicsClientId=cid)
        fixed = p.createMultiBody(0, pad, -1, [0, -0.019, 0], physicsClientId=cid)
        pressing = p.createMultiBody(0.05, pad, -1, [0, 0.019, 0], physicsClientId=cid)
        p.createConstraint(
            pressing, -1, -1, -1, p.JOINT_PRISMATIC, [0, 1, 0], [0, 0, 0], [0, 0.019, 0], physicsClientId=cid
        )
        set_pad_friction(p, cid, fixed, (-1,), mu_pad, patch_radius)
        set_pad_friction(p, cid, pressing, (-1,), mu_pad, patch_radius)
        p.changeDynamics(obj, -1, lateralFriction=mu_obj, spinningFriction=0.0, physicsClientId=cid)
        for b in (obj, pressing):
            p.changeDynamics(
                b,
                -1,
                linearDamping=0,
                angularDamping=0,
                activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
                physicsClientId=cid,
            )
        ramp = up_to / 2000
        for k in range(2120):
            p.applyExternalForce(pressing, -1, [0, -force, 0], [0, 0, 0], p.LINK_FRAME, physicsClientId=cid)
            tau = ramp * max(k - 120, 0)  # squeeze for 0.5 s, then twist ever harder
            p.applyExternalTorque(obj, -1, [0, tau, 0], p.WORLD_FRAME, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
            if abs(p.getBaseVelocity(obj, physicsClientId=cid)[1][1]) > 0.2:
                return tau
        return float("inf")
    finally:
        p.disconnect(cid)


@pytest.mark.parametrize("a, mu_pad, mu_obj, force", [(0.005, 1.0, 0.6, 10.0), (0.003, 0.5, 0.8, 20.0)])
def test_pads_hold_the_analytic_torsion_of_their_patch(a, mu_pad, mu_obj, force):
    """Two pads of patch radius a at grip force N hold 2 · (2/3) μ a N about their normal, μ = μ_pad μ_obj."""
    from bakgrasp.emulate.cell import pad_torsion

    expected = 2 * pad_torsion(mu_pad * mu_obj, a, force)
    assert _slip_torque(a, mu_pad, mu_obj, force, 2 * expected) == pytest.approx(expected, rel=0.05)
    assert _slip_torque(0.0, mu_pad, mu_obj, force, 2 * expected) < 0.05 * expected  # a point contact: none


def test_replacement_moves_the_centre_of_mass_and_turns_about_it(hammer_cell):
    """``placed``: the settled pose turned by dyaw about the vertical through the centre of mass, then
    shifted by (dx, dy); the re-created body sits there."""
    from scipy.spatial.transform import Rotation

    cell, rec, load = hammer_cell
    obj = load()
    com = np.asarray(obj.physics.com)
    pos0, q0 = obj.pose
    pos1, q1 = cell.placed((0.004, -0.003, np.deg2rad(5.0)))
    c0 = pos0 + Rotation.from_quat(q0).apply(com)
    c1 = pos1 + Rotation.from_quat(q1).apply(com)
    np.testing.assert_allclose(c1 - c0, [0.004, -0.003, 0.0], atol=1e-9)
    turn = Rotation.from_quat(q1) * Rotation.from_quat(q0).inv()
    np.testing.assert_allclose(turn.as_rotvec(), [0, 0, np.deg2rad(5.0)], atol=1e-9)
    cell.reset_object((0.004, -0.003, np.deg2rad(5.0)))
    now = cell._object_pose(cell.obj.body, com)
    np.testing.assert_allclose(now[0], pos1, atol=1e-9)
    cell.reset_object()
    np.testing.assert_allclose(cell._object_pose(cell.obj.body, com)[0], pos0, atol=1e-9)


def test_the_guarded_approach_stops_at_the_touch_and_pushes_nothing(hammer_cell):
    """A top-down grasp planned with the palm at the hammer head's top, the gripper alone: the guarded
    approach stops where a finger first touches the head (short of the planned pose) and the object does not
    move; without the guard the gripper drives on to the planned pose and shoves the object."""
    cell, rec, load = hammer_cell
    obj = load()
    g = part_top_grasp(obj, rec, "head", np.pi / 2, 0.0)
    st = cell.st
    try:
        cell.st = st.replace(guard=True)
        guarded = cell.execute(g, 0.0, "pound", alone=True)
        cell.st = st.replace(guard=False)  # the default: the paper's YuMi could not feel the touch
        blind = cell.execute(g, 0.0, "pound", alone=True)
    finally:
        cell.st = st
    assert guarded.short > 0.01, guarded
    assert guarded.pushed < 5e-4, guarded
    assert blind.short == 0.0
    assert blind.pushed > 5e-3, blind


def test_coupled_fingers_close_as_one_and_centre_the_object(hammer_cell):
    """A top-down handle grasp 6 mm off the handle's centre line: coupled, the fingers end where each
    other are (one servo), the first finger to touch shoving the handle to the middle; independent, each
    stops where it touches, 12 mm of closing apart."""
    cell, rec, load = hammer_cell
    obj = load()
    g = part_top_grasp(obj, rec, "handle", 0.0, 0.02)
    R = Grasps.from_array(g).rotations()[0]
    g[:3] += 0.006 * R[:, 1]  # along the closing axis
    st = cell.st
    try:
        cell.st = st.replace(coupled_fingers=True)
        coupled = cell.execute(g, 0.02, "pound", alone=True)
        cell.st = st.replace(coupled_fingers=False)
        apart = cell.execute(g, 0.02, "pound", alone=True)
    finally:
        cell.st = st
    assert abs(coupled.closed[0] - coupled.closed[1]) < 1e-3, coupled
    assert abs(apart.closed[0] - apart.closed[1]) > 8e-3, apart
