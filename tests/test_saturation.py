"""Section 6's remedy for the initial transient: saturate p_dot_d and qdot_d (option, default off).

The joint command alone is capped by default (``limits.saturate_qdot_d``), so the
paper's Fig. 12c transient is the run with it off.
"""

from __future__ import annotations

import numpy as np
import pytest

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate


@pytest.mark.slow
def test_with_saturation_no_speed_or_joint_velocity_limit_is_exceeded(default_run):
    run = simulate(LoadScenario(overrides=["limits.saturate_commands=true"]))
    assert run.completed
    # The commands themselves never exceed the limits, from the first tick on.
    assert np.linalg.norm(run.signals["kinematic_controller"]["p_dot_d_sat"], axis=1).max() <= 0.6 + 1e-12
    assert np.abs(run.signals["redundancy_resolution"]["qdot_d_sat"]).max() <= 1.0 + 1e-12
    # The robot follows them: its joints within the limit, its tcp within 0.5 % of it (dynamics: the
    # joints' by 2e-6 rad/s with eq. (11) on the extrapolated tcp).
    assert np.abs(run.qdot).max() <= 1.0 + 1e-5
    assert np.linalg.norm(run.tcp_velocity(), axis=1).max() <= 0.6 * 1.005
    # Against the default, which caps the joint command alone: the tcp exceeds in the transient ...
    assert np.abs(default_run.qdot).max() <= 1.0 + 1e-3
    assert np.linalg.norm(default_run.tcp_velocity()[default_run.t < 0.2], axis=1).max() > 0.9  # 0.92 m/s
    # ... and against the paper's Fig. 12c, uncapped, where the joints exceed too.
    paper = simulate(LoadScenario(overrides=["limits.saturate_qdot_d=false", "simulation.duration_max=0.2"]))
    assert np.abs(paper.qdot).max() > 1.5  # measured 1.64 rad/s
    # The constraints still hold and the initial error is still corrected.
    assert run.configuration_sigma()[run.t > 1.0].max() <= 1e-3
    assert np.linalg.norm(run.signals["kinematic_controller"]["e_p"][run.t > 1.0], axis=1).max() < 0.01


@pytest.mark.slow
def test_saturation_is_off_by_default(default_run):
    assert not default_run.scenario.limits.saturate_commands
    kc = default_run.signals["kinematic_controller"]
    np.testing.assert_array_equal(kc["p_dot_d_sat"], kc["p_dot_d"])
