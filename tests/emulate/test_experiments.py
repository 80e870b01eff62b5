"""BO's initial design on constructed CNN scores (no physics)."""
from types import SimpleNamespace

import numpy as np

from bakgrasp.emulate.experiments import initial_choices


def _runner(xi: np.ndarray, plannable=lambda i: True):
    return SimpleNamespace(per=SimpleNamespace(xi=xi), candidate_plannable=plannable)


def test_initial_trials_are_the_score_tops_and_distinct():
    """Candidate 2 tops ξ̂1 and ξ̂2: the ξ̂2 trial takes ξ̂2's runner-up; ξ̂3's top is distinct already."""
    xi = np.array([[0.1, 0.8, 0.2], [0.2, 0.1, 0.9], [0.9, 0.9, 0.1], [0.3, 0.2, 0.3]])
    cand = np.arange(4)
    assert initial_choices(_runner(xi), cand, 3, plan_filter=True) == [2, 0, 1]
    # the planner's rejections are skipped first: 2 cannot be planned
    assert initial_choices(_runner(xi, lambda i: i != 2), cand, 3, plan_filter=True) == [3, 0, 1]
    # fewer candidates than trials: the only one repeats
    assert initial_choices(_runner(xi[:1]), np.arange(1), 3, plan_filter=False) == [0, 0, 0]
