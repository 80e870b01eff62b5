"""The paper's 0–4 scoring on constructed grasps in the emulated cell."""
import numpy as np

from bakgrasp.emulate.cell import LIFT_FAILED, NO_LIFT, SUCCESS, WRONG_GRASP, judge
from bakgrasp.config import defaults

from .conftest import part_top_grasp


def test_firm_handle_grasp_succeeds_for_pound(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load()
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert a.score == SUCCESS, a
    assert a.contact_parts == ["handle"]
    assert a.rise > 0.05  # lifted and held (the heavy head tilts the hammer about the grasp: its frame rises < 10 cm)


def test_hammer_head_grasp_is_wrong_for_pound(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load()
    # closing diagonally across the claw hammer's head (straight across, one finger lands on the handle)
    a = cell.execute(part_top_grasp(obj, rec, "head", np.pi / 4, 0.02), 0.02, "pound")
    assert a.score == WRONG_GRASP, a
    assert "head" in a.contact_parts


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


def test_low_friction_object_is_not_lifted(hammer_cell):
    cell, rec, load = hammer_cell
    obj = load(friction=0.05)
    a = cell.execute(part_top_grasp(obj, rec, "handle", 0.0, 0.02), 0.02, "pound")
    assert a.score == NO_LIFT, a
    load()  # the other tests' object


def test_judge_scores_slip_and_outcomes():
    st = defaults().emulate.cell
    assert judge(0.0, 0.0, set(), [], set(), st).score == NO_LIFT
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
