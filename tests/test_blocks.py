"""Each block alone, inputs fixed, against values worked by hand from the equations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sm_drake.blocks.filters import butterworth2_matrices, first_order_factor
from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.blocks.path_conditioning import PathConditioning
from sm_drake.blocks.path_source import FlowerPath, PathSource
from sm_drake.blocks.redundancy_resolution import RedundancyResolution
from sm_drake.blocks.sensor_hold import SensorHold
from sm_drake.blocks.speed_auto_regulation import SpeedAutoRegulation
from sm_drake.constraints import (
    JointLimits,
    JointSpeed,
    PointPlanes,
    ToolCone,
    WorkspacePlanes,
    WorkspaceSpeed,
)
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import MakePlant
from sm_drake.robot.null_space import right_pseudo_inverse
from sm_drake.scenario import ticks_per_sample
from sm_drake.switching import FollowBound

T = 0.0005
ALPHA = 20.0
A = math.exp(-ALPHA * T)  # first-order ZOH factor


def _flower(lam):
    """Eq. (40) typed in from the paper."""
    return np.array(
        [
            0.7818,
            -0.1501 + 0.255 * math.sin(4 * lam) * math.cos(lam - math.pi / 8),
            0.0266 + 0.255 * math.sin(4 * lam) * math.sin(lam - math.pi / 8),
        ]
    )


def _set_state(system, context, values, group=0):
    context.get_mutable_discrete_state(group).SetFromVector(values)


# Filters ---------------------------------------------------------------------


def test_first_order_factor_is_exact_zoh():
    assert first_order_factor(ALPHA, T) == pytest.approx(math.exp(-0.01), rel=1e-15)


def test_butterworth_matrices_are_exact_zoh():
    scipy_linalg = pytest.importorskip("scipy.linalg")
    Ac = np.array([[0.0, 1.0], [-(ALPHA**2), -math.sqrt(2) * ALPHA]])
    Bc = np.array([0.0, ALPHA**2])
    Ad, Bd = butterworth2_matrices(ALPHA, T)
    np.testing.assert_allclose(Ad, scipy_linalg.expm(Ac * T), rtol=1e-13, atol=1e-15)
    # B_d = A^-1 (A_d - I) B for an invertible A.
    np.testing.assert_allclose(Bd, np.linalg.solve(Ac, (Ad - np.eye(2)) @ Bc), rtol=1e-10)
    # Unit DC gain: a held unit input drives f to 1.
    x = np.zeros(2)
    for _ in range(20000):
        x = Ad @ x + Bd
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-9)


# Path source -------------------------------------------------------------------


def test_flower_derivatives_match_finite_differences():
    path = FlowerPath()
    h = 1e-5
    for lam in np.linspace(0, 2 * math.pi, 17):
        v, dv, ddv = path.evaluate(lam)
        np.testing.assert_allclose(v, _flower(lam), atol=1e-15)
        np.testing.assert_allclose(dv, (_flower(lam + h) - _flower(lam - h)) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(
            ddv, (_flower(lam + h) - 2 * _flower(lam) + _flower(lam - h)) / h**2, atol=1e-4
        )


def test_path_source_integrates_lambda_and_evaluates_the_path():
    source = PathSource(FlowerPath(), period=T)
    context = source.CreateDefaultContext()
    _set_state(source, context, [1.0, 0.4])  # lambda_{k-1} = 1, lambda_dot_{k-2} = 0.4
    source.GetInputPort("lambda_dot").FixValue(context, [0.5])
    signals = source.signal_layout.unpack(source.signals(context))
    lam = 1.0 + T * 0.5
    assert signals["lambda"] == pytest.approx(lam, abs=1e-15)
    np.testing.assert_allclose(source.GetOutputPort("p_ref").Eval(context), _flower(lam), atol=1e-15)
    _, dv, ddv = FlowerPath().evaluate(lam)
    np.testing.assert_allclose(signals["p_ref_dot"], 0.5 * dv, atol=1e-15)
    assert signals["lambda_ddot"] == pytest.approx((0.5 - 0.4) / T)
    np.testing.assert_allclose(signals["p_ref_ddot"], 0.25 * ddv + (0.1 / T) * dv, atol=1e-12)
    # The update stores lambda_k and this tick's lambda_dot.
    state = source.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()
    np.testing.assert_allclose(state, [lam, 0.5], atol=1e-15)


def test_path_source_stops_at_lambda_end():
    source = PathSource(FlowerPath(), lambda_end=2 * math.pi, period=T)
    context = source.CreateDefaultContext()
    _set_state(source, context, [2 * math.pi - 1e-5, 1.0])
    source.GetInputPort("lambda_dot").FixValue(context, [1.0])
    assert source.GetOutputPort("lambda").Eval(context)[0] == 2 * math.pi


# Speed auto-regulation --------------------------------------------------------------


def _saa(f_prev, p_dot_d, qdot_d):
    block = SpeedAutoRegulation(
        [WorkspaceSpeed(0.6), JointSpeed(np.ones(6))],
        num_velocities=6,
        lambda_dot_d=1.0,
        alpha=ALPHA,
        period=T,
    )
    context = block.CreateDefaultContext()
    _set_state(block, context, f_prev)
    block.GetInputPort("p_dot_d").FixValue(context, p_dot_d)
    block.GetInputPort("qdot_d").FixValue(context, qdot_d)
    return block, context


def test_saa_switches_each_group_and_filters():
    # Workspace speed 0.7 > 0.6 (u_W = 0); joint speeds all below 1 (u_J = 1).
    block, context = _saa([0.8, 0.5], [0.0, 0.7, 0.0], np.full(6, 0.5))
    s = block.signal_layout.unpack(block.signals(context))
    assert (s["u_w"], s["u_j"]) == (0.0, 1.0)
    assert s["sigma_w"] == pytest.approx(0.1)
    assert s["f_w"] == pytest.approx(A * 0.8)
    assert s["f_j"] == pytest.approx(A * 0.5 + (1 - A))
    assert s["lambda_dot"] == pytest.approx(s["f_w"] * s["f_j"])  # eq. (14)
    # The lambda_dot port is the previous tick's: lambda_dot_d f_W f_J of the state.
    assert block.GetOutputPort("lambda_dot").Eval(context)[0] == pytest.approx(0.8 * 0.5)


def test_saa_joint_group_switches_on_any_joint_and_at_equality():
    block, context = _saa([1.0, 1.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.0, -1.0, 0.0, 0.0])
    s = block.signal_layout.unpack(block.signals(context))
    assert s["u_j"] == 0.0  # sigma = |-1| - 1 = 0 >= 0, eq. (13)
    assert s["u_w"] == 1.0


def test_speed_constraints_keep_their_chattering_margin():
    """Section 6: the SAA's sigma with a safety margin, a fraction of each limit."""
    joints = JointSpeed([1.0, 2.0], margin=0.2)
    np.testing.assert_allclose(joints.sigma(np.zeros(3), np.array([0.5, -1.7])), [0.5 - 0.8, 1.7 - 1.6])
    np.testing.assert_array_equal(joints.qdot_max, [1.0, 2.0])  # the limit itself is kept
    workspace = WorkspaceSpeed(0.6, margin=0.1)
    assert workspace.sigma(np.array([0.0, 0.54, 0.0]), np.zeros(2))[0] == pytest.approx(0.0, abs=1e-15)
    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(ValueError, match=r"^JointSpeed: margin = .*: expected a fraction in \[0, 1\)"):
            JointSpeed([1.0], margin=bad)


def test_follow_bound_scales_the_switching_law_to_its_lower_bound():
    u, u_plus = np.array([0.0, -3.0, 4.0]), 50.0  # |u| = 5 = u+ |k| with |k| = 0.1
    np.testing.assert_array_equal(FollowBound(u, u_plus, 10.0, 0.0)[0], u)  # factor 0: the paper's
    scaled, scaled_plus = FollowBound(u, u_plus, 10.0, 2.0)
    assert scaled_plus == 20.0
    np.testing.assert_allclose(scaled, u * 20.0 / 50.0)
    assert FollowBound(u, u_plus, 40.0, 2.0)[1] == 50.0  # never above the fixed amplitude
    assert FollowBound(u, u_plus, math.inf, 2.0)[1] == 50.0  # transversality fails: the fixed one


def test_saa_lambda_dot_does_not_feed_through():
    block, _ = _saa([1.0, 1.0], np.zeros(3), np.zeros(6))
    port = block.GetOutputPort("lambda_dot").get_index()
    for i in range(block.num_input_ports()):
        assert not block.HasDirectFeedthrough(i, port)


# Path conditioning -------------------------------------------------------------------


def _pca(p_star_prev, p_star_dot_prev, p_ref, f=(0, 0, 0), f_dot=(0, 0, 0)):
    canvas = WorkspacePlanes.Canvas(y_a=0.07, y_b=-0.37, z_c=0.177, z_d=-0.123, K=0.03)
    block = PathConditioning([canvas], alpha=ALPHA, amplitude=0.15, period=T)
    context = block.CreateDefaultContext()
    _set_state(block, context, np.concatenate([f, f_dot, p_star_prev, p_star_dot_prev]))
    block.GetInputPort("p_ref").FixValue(context, p_ref)
    block.GetInputPort("p_ref_dot").FixValue(context, np.zeros(3))
    block.GetInputPort("p_ref_ddot").FixValue(context, np.zeros(3))
    return block, context


def test_pca_inactive_passes_the_reference():
    p = np.array([0.78, -0.1, 0.0])
    block, context = _pca(p, np.zeros(3), p)
    s = block.signal_layout.unpack(block.signals(context))
    assert not s["active"].any()
    np.testing.assert_array_equal(s["u_pc"], 0.0)
    np.testing.assert_array_equal(s["p_ref_star"], p)
    np.testing.assert_allclose(s["sigma"], [-0.17, -0.27, -0.177, -0.123], atol=1e-15)


def test_pca_one_active_plane():
    # p*_{k-1} 5 mm inside plane a, approaching at 0.2 m/s: phi_a = -0.005 + 0.03 * 0.2 = 0.001 >= 0.
    p_prev = np.array([0.78, 0.065, 0.0])
    block, context = _pca(p_prev, np.array([0.0, 0.2, 0.0]), p_prev)
    s = block.signal_layout.unpack(block.signals(context))
    assert s["phi"][0] == pytest.approx(0.001)
    np.testing.assert_array_equal(s["active"], [1, 0, 0, 0])
    # u = -|u_SMp| k/|k| with k = grad sigma_a = e_y (the pseudo-code's line 6 read right).
    np.testing.assert_allclose(s["u_pc"], [0.0, -0.15, 0.0])
    _, Bd = butterworth2_matrices(ALPHA, T)
    np.testing.assert_allclose(s["f_pc"], Bd[0] * s["u_pc"], atol=1e-18)
    np.testing.assert_allclose(s["f_pc_dot"], Bd[1] * s["u_pc"], atol=1e-15)
    np.testing.assert_allclose(s["p_ref_star"], p_prev + s["f_pc"])
    np.testing.assert_allclose(s["p_ref_star_dot"], s["f_pc"] / T)  # p_ref did not move
    assert s["u_plus"] == pytest.approx(0.15)


def test_pca_corner_switches_along_the_sum_of_gradients():
    p_prev = np.array([0.78, 0.07, 0.177])  # on planes a and c
    block, context = _pca(p_prev, np.zeros(3), p_prev)
    s = block.signal_layout.unpack(block.signals(context))
    np.testing.assert_array_equal(s["active"], [1, 0, 1, 0])
    np.testing.assert_allclose(s["u_pc"], [0.0, -0.15 / math.sqrt(2), -0.15 / math.sqrt(2)])


def test_pca_bound_by_hand():
    """Eq. (22)-(23) for plane a with p_ref = p* - f and p*_dot given."""
    f = np.array([0.0, -0.01, 0.0])
    p_ref = np.array([0.78, 0.08, 0.0])
    p_prev = p_ref + f  # on plane a
    block, context = _pca(p_prev, np.zeros(3), p_ref, f=f)
    s = block.signal_layout.unpack(block.signals(context))
    a, K = ALPHA, 0.03
    p_star, p_star_dot = s["p_ref_star"], s["p_ref_star_dot"]
    D = p_ref[1] - (p_star[1] + (math.sqrt(2) / a - 1 / (a**2 * K)) * p_star_dot[1])
    assert s["u_plus_bound"] == pytest.approx(max(D, 0.0) / 1.0, rel=1e-12)


# Kinematic controller ---------------------------------------------------------------


def test_kinematic_controller(kinematics, poses):
    block = KinematicController(RobotKinematics.Puma560(), K_p=20.0)
    context = block.CreateDefaultContext()
    p_star, p_star_dot = np.array([0.7818, -0.1501, 0.0266]), np.array([0.1, 0.2, 0.3])
    block.GetInputPort("p_ref_star").FixValue(context, p_star)
    block.GetInputPort("p_ref_star_dot").FixValue(context, p_star_dot)
    qdot = np.array([0.1, -0.2, 0.3, 0.0, 0.1, 0.5])
    block.GetInputPort("q").FixValue(context, poses["q0"])
    block.GetInputPort("qdot").FixValue(context, qdot)
    kinematics.set_positions(poses["q0"])
    p = kinematics.tcp_position()
    np.testing.assert_allclose(block.GetOutputPort("p_dot_d").Eval(context), p_star_dot + 20 * (p_star - p))
    np.testing.assert_allclose(block.GetOutputPort("e_p").Eval(context), p_star - p)
    # The tcp's actual velocity J qdot over joints 1-5 (joint 6 does not move it).
    np.testing.assert_allclose(
        block.GetOutputPort("p_dot").Eval(context), kinematics.tcp_jacobian() @ qdot[:5]
    )


def test_spray_gun_on_off_flow_and_painted_length():
    from sm_drake.blocks.spray_gun import SprayGun

    for proportional, flow in ((False, 1.0), (True, 0.5)):
        gun = SprayGun(error_threshold=0.01, p_dot_max=0.6, proportional_flow=proportional, period=T)
        context = gun.CreateDefaultContext()
        gun.GetInputPort("p_dot").FixValue(context, [0.0, 0.3, 0.0])
        gun.GetInputPort("e_p").FixValue(context, [0.0, 0.02, 0.0])  # 20 mm: off
        s = gun.signal_layout.unpack(gun.signals(context))
        assert (s["on"], s["flow"], s["painted_length"], s["time_off"]) == (0.0, 0.0, 0.0, T)
        context.SetDiscreteState(gun.EvalUniquePeriodicDiscreteUpdate(context))
        gun.GetInputPort("e_p").FixValue(context, [0.0, 0.005, 0.0])  # 5 mm: on
        s = gun.signal_layout.unpack(gun.signals(context))
        assert s["on"] == 1.0 and s["flow"] == pytest.approx(flow)
        assert s["painted_length"] == pytest.approx(0.3 * T) and s["time_off"] == pytest.approx(T)


# Redundancy resolution ---------------------------------------------------------------


def _rrs(constraints, q, qdot, p_dot_d, g_prev=None, **options):
    kinematics = RobotKinematics.Puma560()
    block = RedundancyResolution(kinematics, constraints, alpha=ALPHA, amplitude=5.0, period=T, **options)
    context = block.CreateDefaultContext()
    state = np.zeros(10)
    if g_prev is not None:
        state[:5] = g_prev
    _set_state(block, context, state)
    block.GetInputPort("q").FixValue(context, q)
    block.GetInputPort("qdot").FixValue(context, qdot)
    block.GetInputPort("p_dot_d").FixValue(context, p_dot_d)
    return block, context


def _jacobian(q):
    kinematics = RobotKinematics.Puma560()
    kinematics.set_positions(q)
    return kinematics.tcp_jacobian()


def test_rrs_without_active_constraints_is_the_base_solution(poses):
    q = poses["q0"]
    p_dot_d = np.array([0.1, -0.2, 0.05])
    block, context = _rrs([JointLimits(np.zeros(5), np.full(5, 20.0), K=0.1)], q, np.zeros(6), p_dot_d)
    s = block.signal_layout.unpack(block.signals(context))
    J = _jacobian(q)
    np.testing.assert_allclose(s["qdot_d"][:5], right_pseudo_inverse(J) @ p_dot_d, atol=1e-14)
    assert s["qdot_d"][5] == 0.0  # joint 6 is not a task joint
    assert not s["active"].any()


def test_rrs_active_constraint_moves_in_the_null_space_only(poses):
    q = poses["q0"]  # q3 is 0.010 rad inside its lower limit
    qdot = np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0])  # and moving towards it
    p_dot_d = np.array([0.1, -0.2, 0.05])
    limits = JointLimits([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0], [5.55, 4.643, 4.521, 4.887, 3.491], K=0.1)
    g_prev = np.zeros(5)
    block, context = _rrs([limits], q, qdot, p_dot_d, g_prev=g_prev, phi_velocity="measured")
    s = block.signal_layout.unpack(block.signals(context))
    np.testing.assert_array_equal(s["active"], [0, 0, 1, 0, 0])
    J = _jacobian(q)
    J_pinv = right_pseudo_inverse(J)
    N = np.eye(5) - J_pinv @ J
    k = np.array([0.0, 0.0, -1.0 / (4.521 / 2), 0.0, 0.0])  # grad |q_norm,3| on the negative side
    u = -5.0 * (N @ k) / np.linalg.norm(N @ k)
    np.testing.assert_allclose(s["u_rr"], u, atol=1e-12)
    np.testing.assert_allclose(s["f_rr"], (1 - A) * u, atol=1e-12)
    np.testing.assert_allclose(s["qdot_d"][:5], J_pinv @ p_dot_d + (1 - A) * u, atol=1e-12)
    # The supervisor does not disturb the task: J qdot_d = p_dot_d.
    np.testing.assert_allclose(J @ s["qdot_d"][:5], p_dot_d, atol=1e-12)
    # and pushes q3 away from its limit.
    assert s["u_rr"][2] > 0


def test_rrs_amplitude_can_follow_its_lower_bound(poses):
    """amplitude_bound_factor: u+ = f x bound (30), at most the fixed amplitude's u+ (Section 6)."""
    limits = JointLimits([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0], [5.55, 4.643, 4.521, 4.887, 3.491], K=0.1)
    p_dot_d = np.array([-0.1, 0.03, -0.01])  # drives q3 further towards its limit: the bound is > 0
    args = ([limits], poses["q0"], np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0]), p_dot_d)
    fixed, context = _rrs(*args, phi_velocity="measured")
    s0 = fixed.signal_layout.unpack(fixed.signals(context))
    assert 0 < s0["u_plus_bound"] < s0["u_plus"] / 2  # room to follow it
    follow, context = _rrs(*args, phi_velocity="measured", amplitude_bound_factor=2.0)
    s = follow.signal_layout.unpack(follow.signals(context))
    assert s["u_plus_bound"] == pytest.approx(s0["u_plus_bound"], rel=1e-12)  # the bound does not depend on u
    assert s["u_plus"] == pytest.approx(2.0 * s0["u_plus_bound"], rel=1e-12)
    np.testing.assert_allclose(s["u_rr"], s0["u_rr"] * s["u_plus"] / s0["u_plus"], atol=1e-12)
    with pytest.raises(ValueError, match=r"amplitude_bound_factor = 0\.5: expected 0 \(the fixed amplitude"):
        _rrs(*args, amplitude_bound_factor=0.5)


def test_rrs_phi_uses_the_chosen_velocity(poses):
    limits = JointLimits([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0], [5.55, 4.643, 4.521, 4.887, 3.491], K=0.1)
    qdot = np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0])
    measured, context = _rrs([limits], poses["q0"], qdot, np.zeros(3), phi_velocity="measured")
    commanded, context_c = _rrs([limits], poses["q0"], qdot, np.zeros(3))  # the default
    # The commanded velocity is the state's previous qdot_d (zero here).
    phi_m = measured.signal_layout.unpack(measured.signals(context))["phi"][2]
    phi_c = commanded.signal_layout.unpack(commanded.signals(context_c))["phi"][2]
    sigma3 = abs((-3.821 + np.pi / 2) / (4.521 / 2)) - 1
    assert phi_c == pytest.approx(sigma3)
    assert phi_m == pytest.approx(sigma3 + 0.1 * 0.2 / (4.521 / 2))


def test_rrs_keeps_the_command_the_robot_was_sent_for_the_commanded_phi(poses):
    """With saturation, the 'commanded' velocity of the next tick is the saturated qdot_d."""
    limits = JointLimits([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0], [5.55, 4.643, 4.521, 4.887, 3.491], K=0.1)
    block, context = _rrs(
        [limits],
        poses["q0"],
        np.zeros(6),
        np.array([2.0, 0.0, 0.0]),
        phi_velocity="commanded",
        qdot_max=np.ones(6),
    )
    s = block.signal_layout.unpack(block.signals(context))
    assert np.abs(s["qdot_d"]).max() > 1.5  # the command asks more than the limit
    state = block.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value()
    np.testing.assert_allclose(state[5:], s["qdot_d_sat"][:5])


def test_rrs_filter_projects_the_previous_state(poses):
    """g_k = N_k (a g_{k-1}) + (1 - a) u: a state outside the null space is projected."""
    q = poses["q0"]
    g_prev = np.array([0.3, -0.1, 0.2, 0.4, -0.5])
    block, context = _rrs([], q, np.zeros(6), np.zeros(3), g_prev=g_prev)
    s = block.signal_layout.unpack(block.signals(context))
    J = _jacobian(q)
    N = np.eye(5) - right_pseudo_inverse(J) @ J
    np.testing.assert_allclose(s["f_rr"], N @ (A * g_prev), atol=1e-14)


def test_rrs_bound_by_hand(poses):
    """Eqs. (30)-(31) for wall f on p4 (the wrist centre), made active by hand."""
    # p4 alone: p4..p6 lie on the tool axis, so their projected gradients are
    # dependent and the bound of all three together is infinite (no transversality).
    walls = PointPlanes.Walls(y_e=0.01, y_f=-0.26, points=[3], K=0.1)
    q = poses["q0"]
    kinematics = RobotKinematics.Puma560()
    kinematics.set_positions(q)
    grad = -kinematics.point_jacobians()[3][1]  # sigma_p4f = -(y_4 - y_f)
    sigma = -(kinematics.point_positions()[3][1] + 0.26)
    # A joint velocity with sigma + K grad . qdot = +0.002, so p4f is active.
    qdot_task = (0.002 - sigma) / 0.1 * grad / (grad @ grad)
    qdot = np.append(qdot_task, 0.0)
    p_dot_d = np.array([0.0, -0.3, 0.1])
    block, context = _rrs([walls], q, qdot, p_dot_d, phi_velocity="measured")
    s = block.signal_layout.unpack(block.signals(context))
    active = [name for name, on in zip(block.names, s["active"], strict=True) if on]
    assert active == ["p4f"]
    i = block.names.index("p4f")
    assert s["phi"][i] == pytest.approx(0.002, abs=1e-12)
    # The bound over every active constraint, eq. (30) with (31).
    kinematics.set_state(q, qdot)
    J = kinematics.tcp_jacobian()
    J_pinv = right_pseudo_inverse(J)
    N = np.eye(5) - J_pinv @ J
    Jp, Ab = kinematics.point_jacobians(), kinematics.point_bias_accelerations()
    rows = {"p4e": (Jp[3][1], Ab[3][1]), "p4f": (-Jp[3][1], -Ab[3][1])}
    G = np.array([rows[name][0] for name in active])
    H = np.array([rows[name][1] for name in active])  # qdot^T H qdot
    F = (1 / (ALPHA * 0.1) - 1) * (G @ qdot_task) + H / ALPHA + G @ (J_pinv @ p_dot_d)
    expected = np.maximum(F, 0).sum() / np.linalg.eigvalsh(G @ N @ G.T)[0]
    assert s["u_plus_bound"] == pytest.approx(expected, rel=1e-9)
    assert s["u_plus"] == pytest.approx(5.0 / np.linalg.norm(N @ G.sum(axis=0)))


def test_tool_cone_switches_back_towards_the_normal(poses):
    cone = ToolCone(0.5, K=0.03)
    q = poses["q0"].copy()
    q[4] += 0.52  # tilt the wrist: beta is about 0.52 rad
    block, context = _rrs([cone], q, np.zeros(6), np.zeros(3))
    s = block.signal_layout.unpack(block.signals(context))
    assert s["active"][0] == 1 and s["sigma"][0] > 0
    kinematics = RobotKinematics.Puma560()
    kinematics.set_positions(q)
    # The switching direction decreases beta.
    assert kinematics.beta_gradient() @ s["u_rr"] < 0


# Joint controller and sensors ---------------------------------------------------------------


def test_joint_controller_is_inverse_dynamics_of_the_velocity_loop(puma, poses):
    plant, instance = MakePlant()
    block = JointController(plant, instance, K_dj=100.0)
    context = block.CreateDefaultContext()
    q, qdot = poses["q0"], np.array([0.1, -0.2, 0.3, 0.0, 0.1, 0.0])
    qdot_d = np.array([0.2, -0.1, 0.1, 0.3, 0.0, 0.0])
    block.GetInputPort("qdot_d").FixValue(context, qdot_d)
    block.GetInputPort("state").FixValue(context, np.concatenate([q, qdot]))
    held = block.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()
    qdd_d = 100.0 * (qdot_d - qdot)
    # tau = M qdd + C qdot - tau_g + D qdot, each term from the plant.
    model, _ = puma
    model_context = model.CreateDefaultContext()
    model.SetPositions(model_context, q)
    model.SetVelocities(model_context, qdot)
    M = model.CalcMassMatrix(model_context)
    Cv = model.CalcBiasTerm(model_context)
    tau_g = model.CalcGravityGeneralizedForces(model_context)
    damping = np.array([model.GetJointByName(f"joint{i}").default_damping() for i in range(1, 7)])
    expected = M @ qdd_d + Cv - tau_g + damping * qdot
    np.testing.assert_allclose(held[:6], qdot_d)
    np.testing.assert_allclose(held[6:12], qdd_d)
    np.testing.assert_allclose(held[12:], expected, rtol=1e-10, atol=1e-10)


def test_sensor_hold_samples_every_tenth_tick():
    assert ticks_per_sample(0.005, 0.0005) == 10
    with pytest.raises(ValueError, match="whole multiple"):
        ticks_per_sample(0.0052, 0.0005)
    hold = SensorHold(1, 1, sample_period=0.005, period=0.0005)
    context = hold.CreateDefaultContext()
    port = hold.GetInputPort("state")
    outputs = []
    for k in range(25):
        port.FixValue(context, [k, -k])  # a signal that changes every tick
        outputs.append(hold.GetOutputPort("q").Eval(context)[0])
        context.SetDiscreteState(hold.EvalUniquePeriodicDiscreteUpdate(context))
    assert outputs == [0] * 10 + [10] * 10 + [20] * 5


def test_min_eigenvalue_closed_forms():
    from sm_drake.switching import min_eigenvalue

    rng = np.random.default_rng(2)
    for n in (1, 2, 3, 5):
        for _ in range(20):
            X = rng.normal(size=(n, n))
            M = X @ X.T
            assert min_eigenvalue(M) == pytest.approx(np.linalg.eigvalsh(M)[0], abs=1e-12)


def test_path_source_reports_no_motion_once_lambda_has_stopped():
    source = PathSource(FlowerPath(), lambda_start=0.0, lambda_end=0.01, period=T)
    context = source.CreateDefaultContext()
    source.GetInputPort("lambda_dot").FixValue(context, [1.0])
    for _ in range(30):  # 10 ticks reach the end at 1 rad/s; 20 more stand still
        context.SetDiscreteState(source.EvalUniquePeriodicDiscreteUpdate(context))
    s = source.signal_layout.unpack(source.signals(context))
    assert s["lambda"] == 0.01 and s["lambda_dot"] == 0.0
    np.testing.assert_array_equal(s["p_ref_dot"], 0.0)


@pytest.mark.parametrize(
    ("qdot_max", "message"),
    [
        (np.ones(5), r"qdot_max = \[1\.0, 1\.0, 1\.0, 1\.0, 1\.0\]: expected a list of 6 finite numbers"),
        (np.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0]), r"qdot_max\[2\] = 0\.0: expected a finite number > 0"),
    ],
)
def test_rrs_refuses_joint_speed_limits_it_cannot_use(qdot_max, message):
    with pytest.raises(ValueError, match=f"^RedundancyResolution: {message}"):
        RedundancyResolution(RobotKinematics.Puma560(), [], qdot_max=qdot_max)
