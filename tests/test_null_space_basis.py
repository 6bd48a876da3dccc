"""The RRS filter does not depend on the null-space basis an SVD returns (eq. (27)).

Replays the RRS of the paper's run on its logged sensor readings three ways:
the block's joint-space filter; the paper's literal filter in the coordinates
of a basis carried continuously from tick to tick; and the literal filter in
the coordinates of whatever basis an SVD returns (here: rotated at random each
sample, as an SVD is free to). The first two agree; the third does not.
"""

from __future__ import annotations

import math

import numpy as np

from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.null_space import null_space_basis, right_pseudo_inverse

A = math.exp(-20.0 * 0.0005)
AMPLITUDE = 5.0


def _replay(run, basis):
    kinematics = RobotKinematics.Puma560()
    constraints = ConfigurationConstraints(run.scenario.redundancy_resolution)
    K = np.concatenate([c.K for c in constraints])
    S = run.signals
    t = run.t
    ticks = np.flatnonzero((t >= 1.2) & (t <= 2.0))
    g = S["redundancy_resolution"]["f_rr"][ticks[0] - 1].copy()  # joint space: B f_RR
    B = null_space_basis(_jacobian(kinematics, S["sensor_hold"]["q"][ticks[0] - 1]))
    f = B.T @ g  # the same state in B's coordinates
    out = []
    rng = np.random.default_rng(3)
    for k in ticks:
        q, qdot = S["sensor_hold"]["q"][k], S["sensor_hold"]["qdot"][k]
        # phi_velocity: commanded (the default): the previous tick's command as sent (capped at the limits)
        qdot_phi = S["redundancy_resolution"]["qdot_d_sat"][k - 1][:5]
        kinematics.set_state(q, qdot)
        J = kinematics.tcp_jacobian()
        parts = [c.evaluate(kinematics) for c in constraints]
        sigma = np.concatenate([p[0] for p in parts])
        gradient = np.concatenate([p[1] for p in parts])
        active = sigma + K * (gradient @ qdot_phi) >= 0
        k_sum = gradient[active].sum(axis=0)
        if basis == "joint space":
            N = np.eye(5) - right_pseudo_inverse(J) @ J
            Nk = N @ k_sum
            u = -AMPLITUDE * Nk / np.linalg.norm(Nk) if np.linalg.norm(Nk) > 1e-6 else np.zeros(5)
            g = N @ (A * g) + (1 - A) * u
            out.append(g.copy())
            continue
        if basis == "carried":
            B = null_space_basis(J, previous=B)
        else:  # what an SVD may return: any orthonormal basis of the same space
            theta = rng.uniform(0, 2 * math.pi)
            R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
            B = null_space_basis(J) @ R
        Bk = B.T @ k_sum
        u = -AMPLITUDE * Bk / np.linalg.norm(Bk) if np.linalg.norm(Bk) > 1e-6 else np.zeros(2)
        f = A * f + (1 - A) * u  # eq. (27) in B's coordinates
        out.append(B @ f)  # B b, the term added to qdot_d
    return np.array(out), S["redundancy_resolution"]["f_rr"][ticks]


def _jacobian(kinematics, q):
    kinematics.set_positions(q)
    return kinematics.tcp_jacobian()


def test_joint_space_filter_is_the_block(short_run):
    replayed, logged = _replay(short_run, "joint space")
    np.testing.assert_allclose(replayed, logged, atol=1e-9)
    assert np.abs(logged).max() > 0.5  # the supervisor acted in this stretch


def test_filter_agrees_with_a_continuously_carried_basis(short_run):
    replayed, logged = _replay(short_run, "carried")
    assert np.abs(replayed - logged).max() < 1e-3 * np.abs(logged).max()  # measured: 2.4e-5


def test_filter_in_arbitrary_svd_coordinates_would_be_garbage(short_run):
    replayed, logged = _replay(short_run, "arbitrary")
    assert np.abs(replayed - logged).max() > 0.5 * np.abs(logged).max()
