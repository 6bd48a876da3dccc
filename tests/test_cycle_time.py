"""Issue 24: the cycle time near the time-optimal bound with every limit held.

The pieces: the p_dot_d the SAA's workspace-speed constraint sees between the 5 ms samples (held
or extrapolated), the joint command capped at the joint speed limits before the joint controller
(Section 6), and no fixed chattering margin in the SAA (docs/choices.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.scenario import ScenarioError

T = 0.0005


def _controller(sample_period=0.005):
    block = KinematicController(RobotKinematics.Puma560(), K_p=20.0, period=T, sample_period=sample_period)
    context = block.CreateDefaultContext()
    block.GetInputPort("p_ref_star").FixValue(context, [0.7818, -0.1501, 0.0266])
    block.GetInputPort("p_ref_star_dot").FixValue(context, [0.0, 0.3, 0.1])
    return block, context


def test_the_extrapolated_command_moves_the_tcp_on_at_its_sampled_velocity_until_the_next_sample(poses):
    """p_dot_d_extrapolated = p_dot_d - K_p tau p_dot, tau the time since the sampling tick; at that
    tick p_dot_d itself, so the joint controller's sample is the same. p_dot_d is line 8's."""
    block, context = _controller()
    q, qdot = poses["q0"], np.array([0.1, -0.2, 0.3, 0.0, 0.1, 0.5])
    block.GetInputPort("q").FixValue(context, q)
    block.GetInputPort("qdot").FixValue(context, qdot)
    s = block.signal_layout.unpack(block.signals(context))
    kinematics = RobotKinematics.Puma560()
    kinematics.set_positions(q)
    np.testing.assert_allclose(s["p_dot_d"], [0.0, 0.3, 0.1] + 20.0 * s["e_p"], atol=1e-15)
    for tick in range(25):
        context.SetTime(tick * T)
        tau = (tick % 10) * T
        extrapolated = block.GetOutputPort("p_dot_d_extrapolated").Eval(context)
        np.testing.assert_allclose(extrapolated, s["p_dot_d"] - 20.0 * tau * s["p_dot"], atol=1e-15)
        if tick % 10 == 0:
            np.testing.assert_array_equal(extrapolated, s["p_dot_d"])
    # e_p, p and the signals are those of the held sample: the paper's, whatever the time.
    np.testing.assert_array_equal(block.signals(context)[3:6], s["e_p"])
    assert not block.num_discrete_state_groups()


def test_the_sample_period_must_be_a_whole_number_of_ticks():
    with pytest.raises(ValueError, match="whole multiple"):
        _controller(sample_period=0.0052)


def test_the_saa_s_reading_between_samples_is_checked():
    from sm_drake.diagram import ValidateScenario
    from sm_drake.scenario import LoadScenario

    with pytest.raises(ScenarioError, match=r"speed_auto_regulation.tcp_between_samples = 'moving'"):
        ValidateScenario(LoadScenario(overrides=["speed_auto_regulation.tcp_between_samples=moving"]))


def test_saturate_qdot_d_caps_the_joint_command_alone():
    """Section 6's cap on qdot_d before the joint controller, without p_dot_d's (saturate_commands)."""
    from sm_drake.apps.simulate import simulate
    from sm_drake.scenario import LoadScenario

    run = simulate(LoadScenario(overrides=["limits.saturate_qdot_d=true", "simulation.duration_max=0.3"]))
    rrs, kc = run.signals["redundancy_resolution"], run.signals["kinematic_controller"]
    assert np.abs(rrs["qdot_d"]).max() > 1.5  # the initial correction asks for more ...
    assert np.abs(rrs["qdot_d_sat"]).max() <= 1.0 + 1e-12  # ... the joint controllers get at most 1 rad/s
    ratio = np.abs(rrs["qdot_d"]).max(axis=1, keepdims=True)
    np.testing.assert_allclose(rrs["qdot_d_sat"], rrs["qdot_d"] / np.maximum(ratio, 1.0), atol=1e-15)
    np.testing.assert_array_equal(kc["p_dot_d_sat"], kc["p_dot_d"])  # the tcp's command is not capped
    assert np.abs(run.qdot).max() <= 1.0 + 1e-6
