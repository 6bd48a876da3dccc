"""The paper's Section 7 results (Figs. 7-12), as assertions on the default run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cases import LITERAL

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate
from sm_drake.run.summary import summarize

CANVAS = {"y": (-0.37, 0.07), "z": (-0.123, 0.177)}


@pytest.mark.slow
def test_task_completes(default_run):
    lam = default_run.signals["path_source"]["lambda"]
    assert default_run.completed
    assert lam[-1] == pytest.approx(2 * math.pi)
    assert 6.3 < default_run.task_time < 15.0


@pytest.mark.slow
def test_lambda_waits_for_the_initial_error_then_runs_at_the_desired_rate(default_run):
    """Fig. 11: lambda_dot = 0 while the initial error is corrected; = lambda_dot_d when free."""
    t = default_run.t
    saa = default_run.signals["speed_auto_regulation"]
    lambda_dot = saa["lambda_dot"]
    # The first 50 ms: the error correction alone exceeds 0.6 m/s, so lambda stands still.
    assert np.all(lambda_dot[t < 0.05] == 0.0)
    np.testing.assert_allclose(lambda_dot, 1.0 * saa["f_w"] * saa["f_j"], atol=1e-15)  # eq. (14)
    # Where no velocity constraint has been active for 0.35 s (7 filter time
    # constants), lambda_dot is lambda_dot_d.
    free = (saa["u_w"] == 1) & (saa["u_j"] == 1)
    window = int(0.35 / 0.0005)
    settled = np.convolve(free, np.ones(window), mode="full")[: len(free)] == window
    assert settled.sum() * 0.0005 > 0.1
    assert lambda_dot[settled].min() > 0.999


@pytest.mark.slow
def test_every_pca_constraint_acts_and_the_reference_stays_on_the_canvas(default_run):
    """Figs. 7 and 8."""
    pca = default_run.signals["path_conditioning"]
    assert default_run.constraint_names["path_conditioning"] == ("a", "b", "c", "d")
    assert pca["active"].any(axis=0).all()
    p_star = pca["p_ref_star"]
    for axis, (low, high) in zip((1, 2), CANVAS.values(), strict=True):
        assert p_star[:, axis].min() >= low - 1e-3
        assert p_star[:, axis].max() <= high + 1e-3
    # f_PC is non-zero whenever a constraint is active (Fig. 7c).
    active = pca["active"].any(axis=1)
    assert np.all(np.linalg.norm(pca["f_pc"][active], axis=1) > 0)
    # The original path does leave the canvas: the PCA had work to do.
    p_ref = default_run.signals["path_source"]["p_ref"]
    assert p_ref[:, 1].max() > 0.1 and p_ref[:, 2].min() < -0.2


@pytest.mark.slow
def test_rrs_constraints_of_all_three_kinds_act_and_hold(default_run):
    """Figs. 9 and 10: four or more constraints active, all kinds; none violated after 1 s."""
    names = default_run.constraint_names["redundancy_resolution"]
    active = default_run.signals["redundancy_resolution"]["active"].any(axis=0)
    acted = {name for name, on in zip(names, active, strict=True) if on}
    assert len(acted) >= 4, acted
    assert any(name.startswith("p") for name in acted)  # link planes
    assert any(name.startswith("q") for name in acted)  # joint limits
    assert "or" in acted  # orientation
    sigma = default_run.configuration_sigma()  # at the true robot state
    after = default_run.t > 1.0
    assert sigma[after].max() <= 1e-3, dict(zip(names, sigma[after].max(axis=0), strict=True))
    # p1 stays static (footnote 7).
    assert np.ptp(sigma[:, names.index("p1e")]) < 1e-12


@pytest.mark.slow
def test_initial_error_is_corrected(default_run):
    e = np.linalg.norm(default_run.signals["kinematic_controller"]["e_p"], axis=1)
    assert e[0] == pytest.approx(0.1225, abs=1e-3)  # |[0.05, 0.1, -0.05]| = 122 mm
    assert e[default_run.t > 1.0].max() < 0.010


@pytest.mark.slow
def test_workspace_speed_within_five_percent_after_the_transient(default_run):
    speed = np.linalg.norm(default_run.tcp_velocity(), axis=1)
    assert speed[default_run.t > 1.0].max() <= 0.6 * 1.05
    assert speed[default_run.t < 0.1].max() > 0.6  # the transient exceeds it, as Fig. 12b shows


@pytest.mark.slow
def test_bounds_are_computed_beside_the_amplitudes(default_run):
    for block in ("path_conditioning", "redundancy_resolution"):
        s = default_run.signals[block]
        active = s["active"].any(axis=1)
        assert np.all(s["u_plus_bound"][~active] == 0.0)
        bound = s["u_plus_bound"][active]
        assert np.all(bound >= 0.0) and np.isfinite(bound).mean() > 0.9
        assert np.all(s["u_plus"][active] > 0.0)


# The literal reading's results (tests/cases.py), measured with `sm-drake run --no-log --set
# redundancy_resolution.phi_velocity=measured --set speed_auto_regulation.tcp_between_samples=held
# --set limits.saturate_qdot_d=false`:
BEFORE = {  # task time s, max and RMS tracking error after 1 s, m
    "puma560_spray_painting": (9.861, 5.48e-3, 1.86e-3),
    "arm4r_flower": (6.679, 2.11e-3, 0.87e-3),
}


@pytest.fixture(scope="module")
def arm4r_run():
    return simulate(LoadScenario("arm4r_flower"))


def _check_the_paper_s_claims(run):
    """Fig. 12c's claim and the constraints, on one run."""
    assert run.completed
    summary = summarize(run)
    after = run.t > 1.0
    limits = np.asarray(run.scenario.limits.qdot_max)
    qdot = np.abs(run.qdot[after])
    # Every joint within its own limit + 5 % after the start (Fig. 12c) ...
    assert np.all(qdot.max(axis=0) <= limits * 1.05), qdot.max(axis=0)
    assert summary.joint_speed_time_above == 0.0
    # ... and no oscillation: RMS about the 100 ms moving average. What is left (0.036 rad/s on the
    # PUMA) is the steps of joint speed where RRS constraints engage; the velocity-only time-optimal
    # profile along the same path scores 0.041 (docs/choices.md), the literal reading 0.19.
    assert summary.ringing <= 0.04
    # PCA on p*_ref and RRS on the true robot state within the chattering band (1 mm, 1e-3, 1 mrad).
    assert run.signals["path_conditioning"]["sigma"].max(initial=-1) <= 1e-3
    assert run.configuration_sigma()[after].max(initial=-1) <= 1e-3
    assert np.linalg.norm(run.tcp_velocity(), axis=1)[after].max() <= run.scenario.limits.p_dot_max * 1.05
    task_time, error_max, error_rms = BEFORE[run.scenario.name]
    assert run.task_time == pytest.approx(task_time, rel=0.10)
    assert summary.error_max == pytest.approx(error_max, rel=0.10)
    assert summary.error_rms == pytest.approx(error_rms, rel=0.10)
    return summary


@pytest.mark.slow
def test_fig12c_joint_speeds_within_their_limits_and_no_ringing(default_run):
    """The paper's Section 7.4: speeds within the limits except at the beginning (docs/choices.md)."""
    summary = _check_the_paper_s_claims(default_run)
    assert summary.joint_speed_max <= 1.0 + 1e-3  # the joint command is capped at the limit (dynamics: 1e-4)


@pytest.mark.slow
def test_the_second_robot_meets_the_same_claims(arm4r_run):
    _check_the_paper_s_claims(arm4r_run)


@pytest.mark.slow
def test_the_literal_main_loop_reading_rings(default_run):
    """phi_RR from the sampled qdot puts the joint controller and the 5 ms hold in the sliding loop."""
    literal = simulate(LoadScenario(overrides=LITERAL))
    summary = summarize(literal)
    assert literal.completed and literal.task_time == pytest.approx(9.861, abs=1e-3)
    assert summary.joint_speed_max > 2.0 and summary.joint_speed_joint == 4
    assert summary.ringing > 0.15  # at 10-12 Hz (docs/choices.md)
    assert summary.ringing > 5 * summarize(default_run).ringing


@pytest.mark.slow
def test_summary_reports_amplitudes_below_their_bounds_and_torque_saturation(default_run):
    """The summary says when the switching amplitude falls below (22)/(30), and when the actuators
    saturate."""
    summary = summarize(default_run)
    rrs = next(a for a in summary.amplitudes if a.block == "redundancy_resolution")
    signals = default_run.signals["redundancy_resolution"]
    below = signals["active"].any(axis=1) & (signals["u_plus"] < signals["u_plus_bound"])
    assert rrs.time_below == pytest.approx(below.sum() * 0.0005)
    if below.any():
        assert rrs.first_below == pytest.approx(default_run.t[below][0])
        assert 0 <= rrs.worst_ratio < 1  # 0: active with k in the range of J+ (|N k| ~ 0), no direction
    # The initial error asks for more torque than the PUMA has; the plant clamps it.
    tau = np.abs(default_run.signals["joint_controller"]["tau"])
    limits = np.array([97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
    assert summary.torques.time_saturated == pytest.approx((tau > limits).any(axis=1).sum() * 0.0005)
    assert summary.torques.time_saturated > 0 and summary.torques.worst_ratio > 1
    assert not (tau[default_run.t > 0.5] > limits).any()  # only during the initial correction
    text = summary.format()
    assert "torques SATURATED at the effort limits" in text
    assert "redundancy_resolution:" in text and "path_conditioning:" in text


@pytest.mark.slow
def test_the_gun_is_off_at_the_start_and_on_once_the_error_is_small(default_run):
    """Section 7.1.1: paint only on target."""
    gun = default_run.signals["spray_gun"]
    e = np.linalg.norm(default_run.signals["kinematic_controller"]["e_p"], axis=1)
    assert gun["on"][0] == 0.0 and e[0] > 0.1  # 122 mm: off
    np.testing.assert_array_equal(gun["on"], (e < 0.01).astype(float))
    assert gun["on"][default_run.t > 1.0].all()  # on for the rest of the run
    summary = summarize(default_run)
    assert summary.gun_off_time == pytest.approx((gun["on"] == 0).sum() * 0.0005)
    assert 3.0 < summary.painted_length < 5.0  # the flower inside the canvas, m
    assert "spray gun: painted" in summary.format()


@pytest.mark.slow
def test_the_joint_speed_summary_weighs_each_joint_against_its_own_limit(short_run):
    import dataclasses

    limits = [3.0, 3.0, 3.0, 0.5, 3.0, 3.0]
    scenario = LoadScenario(overrides=[f"limits.qdot_max={limits}", "simulation.duration_max=3.0"])
    summary = summarize(dataclasses.replace(short_run, scenario=scenario))
    speeds = np.abs(short_run.qdot[short_run.t > scenario.simulation.transient]).max(axis=0)
    worst = int(np.argmax(speeds / limits))
    assert summary.joint_speed_joint == worst + 1
    assert summary.joint_speed_limit == limits[worst]
    assert summary.joint_speed_max == pytest.approx(speeds[worst])
