"""Issue 24: the cycle time near the time-optimal bound with every limit held.

The pieces: the kinematic controller's tcp between the 5 ms samples (held or extrapolated), the
joint command capped at the joint speed limits before the joint controller (Section 6), and no
fixed chattering margin in the SAA (docs/choices.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.scenario import ScenarioError

T = 0.0005


def _controller(mode):
    block = KinematicController(RobotKinematics.Puma560(), K_p=20.0, tcp_between_samples=mode, period=T)
    context = block.CreateDefaultContext()
    block.GetInputPort("p_ref_star").FixValue(context, [0.7818, -0.1501, 0.0266])
    block.GetInputPort("p_ref_star_dot").FixValue(context, [0.0, 0.3, 0.1])
    return block, context


def _read(block, context, q, qdot):
    block.GetInputPort("q").FixValue(context, q)
    block.GetInputPort("qdot").FixValue(context, qdot)
    s = block.signal_layout.unpack(block.signals(context))
    if block.num_discrete_state_groups():
        context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
    return s


def test_the_extrapolated_tcp_moves_on_at_the_sampled_velocity_until_the_next_reading(poses):
    """p_dot_d = p*_dot + K_p (e_p - tau p_dot), tau the time since the reading came; at the reading
    itself the same as the held tcp's (so the joint controller's sample is unchanged)."""
    held, held_context = _controller("held")
    extrapolated, context = _controller("extrapolated")
    q, qdot = poses["q0"], np.array([0.1, -0.2, 0.3, 0.0, 0.1, 0.5])
    for sample in range(3):
        q_k, qdot_k = q + 0.01 * sample, qdot * (1 + 0.1 * sample)
        for tick in range(10):
            s = _read(extrapolated, context, q_k, qdot_k)
            h = _read(held, held_context, q_k, qdot_k)
            np.testing.assert_array_equal(s["e_p"], h["e_p"])  # the paper's error, as plotted
            np.testing.assert_array_equal(s["p_dot"], h["p_dot"])
            tau = tick * T
            np.testing.assert_allclose(s["p_dot_d"], h["p_dot_d"] - 20.0 * tau * h["p_dot"], atol=1e-15)
            if tick == 0:
                np.testing.assert_array_equal(s["p_dot_d"], h["p_dot_d"])
    assert not held.num_discrete_state_groups()  # held keeps no state, as before


def test_a_reading_that_does_not_change_ages_and_a_robot_at_rest_needs_none(poses):
    block, context = _controller("extrapolated")
    q = poses["q0"]
    first = _read(block, context, q, np.zeros(6))
    later = [_read(block, context, q, np.zeros(6)) for _ in range(25)]
    for s in later:  # at rest p_dot = 0: nothing to extrapolate, however old the reading
        np.testing.assert_array_equal(s["p_dot_d"], first["p_dot_d"])


def test_the_tcp_between_samples_is_checked():
    from sm_drake.diagram import ValidateScenario
    from sm_drake.scenario import LoadScenario

    with pytest.raises(ScenarioError, match=r"kinematic_controller.tcp_between_samples = 'moving'"):
        ValidateScenario(LoadScenario(overrides=["kinematic_controller.tcp_between_samples=moving"]))
    with pytest.raises(ValueError, match="held or extrapolated"):
        KinematicController(RobotKinematics.Puma560(), tcp_between_samples="moving")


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
