"""One tick of the diagram is one pass of the appendix's Main Loop.

The strongest check: an independent, plain-Python transcription of the Main
Loop, fed the same sensor readings, reproduces every logged signal of every
tick. A block that delayed its output by one tick would fail it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sm_drake.blocks.filters import butterworth2_matrices
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.null_space import right_pseudo_inverse

T = 0.0005
ALPHA = 20.0
Q_MID = np.array([0.0, math.pi / 2, -math.pi / 2, math.pi / 6, 0.0])
DQ_MAX = np.array([5.55, 4.643, 4.521, 4.887, 3.491])


def _v(lam):
    return np.array(
        [
            0.7818,
            -0.1501 + 0.255 * math.sin(4 * lam) * math.cos(lam - math.pi / 8),
            0.0266 + 0.255 * math.sin(4 * lam) * math.sin(lam - math.pi / 8),
        ]
    )


class MainLoop:
    """The appendix's Main Loop, SAA, PCA and RRS, written out from the paper.

    With the documented choices of docs/choices.md: exact-ZOH filters, the
    amplitude read as |u_SM| k/|k|, the RRS filter kept in joint space and
    projected, f_SA(0) = 0, phi_RR with the previous tick's command (the
    kinematic framework of 5.1), the SAA's eq. (11) on p_dot_d from the tcp
    extrapolated since the last sample, no fixed chattering margin, and the
    joint command capped at qdot_max before the joint controller (which the
    previous tick's command in phi_RR is).
    """

    def __init__(self):
        self.kinematics = RobotKinematics.Puma560()
        self.lam, self.lam_dot = 0.0, 0.0
        self.f_sa = np.zeros(2)
        self.p_star, self.p_star_dot = _v(0.0), np.zeros(3)
        self.x_pc = np.zeros((2, 3))
        self.Ad, self.Bd = butterworth2_matrices(ALPHA, T)
        self.g = np.zeros(5)
        self.qdot_d = np.zeros(5)  # the previous tick's command, in phi_RR
        self.a = math.exp(-ALPHA * T)
        self.k = 0  # the tick, for the time since the last 5 ms sample

    def pca(self, p_ref):
        y, z = self.p_star[1], self.p_star[2]
        yd, zd = self.p_star_dot[1], self.p_star_dot[2]
        K = 0.03
        planes = [  # (sigma, gradient) of eqs. (32)-(35)
            (y - 0.07, K * yd, np.array([0, 1.0, 0])),
            (-(y + 0.37), -K * yd, np.array([0, -1.0, 0])),
            (z - 0.177, K * zd, np.array([0, 0, 1.0])),
            (-(z + 0.123), -K * zd, np.array([0, 0, -1.0])),
        ]
        k = np.zeros(3)
        for sigma, rate, gradient in planes:
            if sigma + rate >= 0:
                k += gradient
        u = np.zeros(3) if np.linalg.norm(k) <= 1e-6 else -0.15 * k / np.linalg.norm(k)
        self.x_pc = self.Ad @ self.x_pc + np.outer(self.Bd, u)
        return p_ref + self.x_pc[0]

    def rrs_constraints(self, q):
        kin = self.kinematics
        P, Jp = kin.point_positions(), kin.point_jacobians()
        rows = [(P[i][1] - 0.01, Jp[i][1], 0.1) for i in range(6)]  # p_i e
        rows += [(-(P[i][1] + 0.26), -Jp[i][1], 0.1) for i in range(6)]  # p_i f
        q_norm = (q[:5] - Q_MID) / (DQ_MAX / 2)
        for i in range(5):
            gradient = np.zeros(5)
            gradient[i] = np.sign(q_norm[i]) / (DQ_MAX[i] / 2)
            rows.append((abs(q_norm[i]) - 1, gradient, 0.1))
        rows.append((kin.beta() - 0.5, kin.beta_gradient(), 0.03))
        return rows

    def tick(self, q, qdot):
        self.lam = min(self.lam + T * self.lam_dot, 2 * math.pi)  # line 3
        p_ref = _v(self.lam)  # line 4
        p_star_prev = self.p_star  # line 5
        self.p_star = self.pca(p_ref)  # line 6
        self.p_star_dot = (self.p_star - p_star_prev) / T  # line 7
        kin = self.kinematics
        kin.set_positions(q)
        p_dot_d = self.p_star_dot + 20.0 * (self.p_star - kin.tcp_position())  # line 8
        J = kin.tcp_jacobian()
        J_pinv = right_pseudo_inverse(J)
        N = np.eye(5) - J_pinv @ J
        k = np.zeros(5)  # RRS, line 9
        for sigma, gradient, K in self.rrs_constraints(q):
            if sigma + K * gradient @ self.qdot_d >= 0:
                k += gradient
        Nk = N @ k
        u = np.zeros(5) if np.linalg.norm(Nk) <= 1e-6 else -5.0 * Nk / np.linalg.norm(Nk)
        self.g = N @ (self.a * self.g) + (1 - self.a) * u
        qdot_d = J_pinv @ p_dot_d + self.g  # line 10
        self.qdot_d = qdot_d / max(1.0, np.max(np.abs(qdot_d)))  # what the robot is sent: within 1 rad/s
        tau = (self.k % 10) * T  # since the last sample
        self.k += 1
        p_dot_d_now = p_dot_d - 20.0 * tau * (J @ qdot[:5])  # the tcp moved on at its sampled velocity
        u_w = 0.0 if np.linalg.norm(p_dot_d_now) - 0.6 >= 0 else 1.0  # SAA, line 11
        u_j = 0.0 if np.max(np.abs(qdot_d)) - 1.0 >= 0 else 1.0
        self.f_sa = self.a * self.f_sa + (1 - self.a) * np.array([u_w, u_j])
        self.lam_dot = 1.0 * self.f_sa.prod()
        return dict(lam=self.lam, p_ref=p_ref, p_star=self.p_star, p_dot_d=p_dot_d, qdot_d=qdot_d)


@pytest.mark.slow
def test_every_tick_is_one_main_loop_pass(short_run):
    S = short_run.signals
    sensors = S["sensor_hold"]
    loop = MainLoop()
    ticks = len(short_run.t)
    assert ticks == 6001  # 0 to 3 s, every 0.5 ms
    for k in range(ticks):
        ref = loop.tick(sensors["q"][k], sensors["qdot"][k])
        assert ref["lam"] == pytest.approx(S["path_source"]["lambda"][k], abs=1e-12)
        np.testing.assert_allclose(S["path_source"]["p_ref"][k], ref["p_ref"], atol=1e-12)
        np.testing.assert_allclose(S["path_conditioning"]["p_ref_star"][k], ref["p_star"], atol=1e-10)
        np.testing.assert_allclose(S["kinematic_controller"]["p_dot_d"][k], ref["p_dot_d"], atol=1e-7)
        np.testing.assert_allclose(S["redundancy_resolution"]["qdot_d"][k][:5], ref["qdot_d"], atol=1e-7)
    # The run had something to reproduce: constraints of every algorithm acted.
    assert S["path_conditioning"]["active"].any()
    assert S["redundancy_resolution"]["active"].any()
    assert (S["speed_auto_regulation"]["u_w"] == 0).any()


def test_sensors_are_fresh_at_each_sample_and_held_between(short_run):
    q_sensor = short_run.signals["sensor_hold"]["q"]
    for k in range(0, 200):
        sample = 10 * (k // 10)
        np.testing.assert_array_equal(q_sensor[k], short_run.q[sample])


def test_joint_controller_samples_every_tenth_tick_without_delay(short_run):
    """tau computed at t = 10 m T from that very tick's qdot_d and robot state."""
    S = short_run.signals
    held = S["joint_controller"]["qdot_d"]
    qdot_d = S["redundancy_resolution"]["qdot_d_sat"]  # the RRS's command as sent (capped at the limits)
    # A log at t_k shows the state before the update at t_k: the sample of
    # tick 10 m appears from tick 10 m + 1 to tick 10 m + 10.
    for m in range(50):
        for j in range(1, 11):
            np.testing.assert_array_equal(held[10 * m + j], qdot_d[10 * m])
    qdd = S["joint_controller"]["qdd_d"]
    np.testing.assert_allclose(qdd[11], 100.0 * (qdot_d[10] - short_run.qdot[10]), atol=1e-12)


def test_a_change_of_p_ref_reaches_qdot_d_within_the_same_tick(short_run):
    """Move lambda in the context at t = 1 s and look downstream without any update."""
    from pydrake.systems.analysis import Simulator

    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import MakeTrackingDiagram

    diagram, handles, _ = MakeTrackingDiagram(LoadScenario())
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = handles.plant.GetMyMutableContextFromRoot(context)
    handles.plant.SetPositions(plant_context, handles.robot, short_run.scenario.robot.q0)
    simulator.AdvanceTo(0.25)
    blocks = handles.blocks()

    def outputs():
        return {
            name: blocks[name].GetOutputPort(port).Eval(blocks[name].GetMyContextFromRoot(context)).copy()
            for name, port in [
                ("path_source", "p_ref"),
                ("path_conditioning", "p_ref_star"),
                ("kinematic_controller", "p_dot_d"),
                ("redundancy_resolution", "qdot_d"),
            ]
        }

    before = outputs()
    source_context = handles.path_source.GetMyMutableContextFromRoot(context)
    state = source_context.get_mutable_discrete_state(0)
    state.SetAtIndex(0, state.GetAtIndex(0) + 0.01)  # lambda_{k-1} + 0.01
    after = outputs()
    for name in before:
        assert np.abs(after[name] - before[name]).max() > 1e-6, f"{name} did not see this tick's p_ref"
