"""The cycle time near the time-optimal bound with every limit held.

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
    from sm_drake.load import LoadScenario

    with pytest.raises(ScenarioError, match=r"speed_auto_regulation.tcp_between_samples = 'moving'"):
        ValidateScenario(LoadScenario(overrides=["speed_auto_regulation.tcp_between_samples=moving"]))


def test_saturate_qdot_d_caps_the_joint_command_alone():
    """Section 6's cap on qdot_d before the joint controller, without p_dot_d's (saturate_commands)."""
    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate

    run = simulate(LoadScenario(overrides=["limits.saturate_qdot_d=true", "simulation.duration_max=0.3"]))
    rrs, kc = run.signals["redundancy_resolution"], run.signals["kinematic_controller"]
    assert np.abs(rrs["qdot_d"]).max() > 1.5  # the initial correction asks for more ...
    assert np.abs(rrs["qdot_d_sat"]).max() <= 1.0 + 1e-12  # ... the joint controllers get at most 1 rad/s
    ratio = np.abs(rrs["qdot_d"]).max(axis=1, keepdims=True)
    np.testing.assert_allclose(rrs["qdot_d_sat"], rrs["qdot_d"] / np.maximum(ratio, 1.0), atol=1e-15)
    np.testing.assert_array_equal(kc["p_dot_d_sat"], kc["p_dot_d"])  # the tcp's command is not capped
    assert np.abs(run.qdot).max() <= 1.0 + 1e-6


# The cycle-time targets, on each robot (docs/choices.md's table): the task time within 3 % of sm-drake
# bench's cycle-time bound along the executed path, every joint and the tcp within their limits
# + 2 % after the transient, the PCA and RRS constraints within 1e-3. Its ringing target (0.02 rad/s)
# is not met: what rings is the joint speeds' steps where RRS constraints engage, which a speed
# profile near the bound cannot avoid along this path (the velocity-only time-optimal profile along
# the PUMA's scores 0.041, tools/cycle_time_variants.py --optimal); the bound here is the level reached.
RINGING = {"puma560_spray_painting": 0.04, "arm4r_flower": 0.02, "panda_wall_painting": 0.03}


def _check_the_cycle_time_and_the_limits(run):
    from sm_drake.run.summary import summarize
    from sm_drake.scenario import JointSpeedLimits
    from sm_drake.studies.bench import CycleTimeBound

    assert run.completed
    scenario = run.scenario
    bound = CycleTimeBound(run)
    assert bound["ratio"] <= 1.03, bound
    after = run.t > scenario.simulation.transient
    limits = JointSpeedLimits(scenario.limits, run.qdot.shape[1])
    assert np.all(np.abs(run.qdot[after]) <= limits * 1.02)
    assert np.linalg.norm(run.tcp_velocity()[after], axis=1).max() <= scenario.limits.p_dot_max * 1.02
    assert run.signals["path_conditioning"]["sigma"].max() <= 1e-3
    assert run.configuration_sigma()[after].max() <= 1e-3
    assert summarize(run).ringing <= RINGING[scenario.name]
    return bound


def test_the_case_study_runs_near_its_cycle_time_bound_within_every_limit(default_run):
    bound = _check_the_cycle_time_and_the_limits(default_run)
    assert bound["ratio"] == pytest.approx(1.010, abs=1e-3)  # 9.726 s against 9.632 s
    # The robot's joints stay within their limits because the command it gets is capped there ...
    sent = np.abs(default_run.signals["redundancy_resolution"]["qdot_d_sat"])
    assert sent.max() <= 1.0 + 1e-12
    # ... while the SAA's joint constraint, on the uncapped command, chatters about the limit.
    after = default_run.t > 1.0
    assert 1.05 < np.abs(default_run.signals["redundancy_resolution"]["qdot_d"][after]).max() < 1.2


@pytest.mark.parametrize("name", ["arm4r_flower", "panda_wall_painting"])
def test_the_other_robots_run_near_their_cycle_time_bounds_within_every_limit(name):
    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate

    _check_the_cycle_time_and_the_limits(simulate(LoadScenario(name)))


def test_the_fixed_margin_is_one_set_away():
    """The fixed margin of 0.2, eq. (11) on the held tcp, the joint command not capped: 10.664 s."""
    from cases import FIXED_MARGIN

    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate
    from sm_drake.studies.bench import CycleTimeBound

    run = simulate(LoadScenario(overrides=FIXED_MARGIN))
    assert run.task_time == pytest.approx(10.664, abs=1e-3)
    assert CycleTimeBound(run)["ratio"] == pytest.approx(1.109, abs=1e-3)
    assert np.abs(run.qdot[run.t > 1.0]).max() < 0.91  # joint 4's plateaus 16 % below its limit
