"""BO's initial design on constructed CNN scores (no physics)."""

import numpy as np

from bakgrasp.planner.ranking import initial_choices


def test_initial_trials_are_the_score_tops_and_distinct():
    """Candidate 2 tops ξ̂1 and ξ̂2: the ξ̂2 trial takes ξ̂2's runner-up; ξ̂3's top is distinct already."""
    xi = np.array([[0.1, 0.8, 0.2], [0.2, 0.1, 0.9], [0.9, 0.9, 0.1], [0.3, 0.2, 0.3]])
    cand = np.arange(4)
    assert initial_choices(xi, cand, 3, lambda i: True) == [2, 0, 1] == initial_choices(xi, cand, 3)
    # the planner's rejections are skipped first: 2 cannot be planned
    assert initial_choices(xi, cand, 3, lambda i: i != 2) == [3, 0, 1]
    # fewer candidates than trials: the only one repeats
    assert initial_choices(xi[:1], np.arange(1), 3) == [0, 0, 0]


def test_unit_lengthscales_keep_one_physical_scale_per_coordinate():
    """2 cm along a 20 cm and a 40 cm box: 0.1 and 0.05 of the unit cube; n over [−1, 1]; ψ, d over their ranges."""
    import pytest

    from bakgrasp.config import ConfigError, compose, settings
    from bakgrasp.emulate.experiments import session_settings
    from bakgrasp.grasp import SearchBox
    from bakgrasp.planner.session import session_bo

    ls_keys = "planner.session.lengthscales={point: 0.02, normal: 0.5, roll: 0.5, standoff: 0.01}"
    cfg = settings(compose([ls_keys]))
    # one setting, two users: the emulated experiments' sessions take the planner session's priors
    assert "lengthscales" not in cfg.emulate.experiments.model_fields
    ex = session_settings(cfg.emulate.experiments, cfg.planner.session)
    assert (ex.lengthscale, ex.lengthscales, ex.phi_lengthscale) == (0.2, cfg.planner.session.lengthscales, None)
    assert (ex.trials, ex.method) == (cfg.emulate.experiments.trials, cfg.emulate.experiments.methods[0])
    box = SearchBox(np.array([-0.1, -0.2, 0.0]), np.array([0.1, 0.2, 0.05]), (0.0, np.pi / 2), (0.0, 0.03))
    ls = session_bo(cfg.bo, cfg.planner.session, box).lengthscale
    np.testing.assert_allclose(ls, [0.1, 0.05, 0.4, 0.25, 0.25, 0.25, 0.5 / (np.pi / 2), 1 / 3])
    with pytest.raises(ConfigError, match="planner.session.lengthscales.standoff: missing"):
        settings(compose(["planner.session.lengthscales={point: 0.02, normal: 0.5, roll: 0.5}"]))
    with pytest.raises(ConfigError, match="planner.session.lengthscales.roll=0.0: Input should be greater than 0"):
        settings(compose([ls_keys.replace("roll: 0.5", "roll: 0.0")]))
