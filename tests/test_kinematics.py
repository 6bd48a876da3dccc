"""RobotKinematics against finite differences, and the null-space algebra."""

from __future__ import annotations

import numpy as np
import pytest

from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import LoadNamedPoses, MakePlant, ModelError
from sm_drake.robot.null_space import null_space_basis, null_space_projector, right_pseudo_inverse

STEP = 1e-6  # rad, central differences


def _central_difference(kinematics, q, quantity):
    """d quantity / dq over the task joints (joints 1..n of the PUMA), last axis = joint."""
    columns = []
    for j in range(kinematics.n):
        dq = np.zeros_like(q)
        dq[j] = STEP
        kinematics.set_positions(q + dq)
        plus = np.array(quantity())
        kinematics.set_positions(q - dq)
        minus = np.array(quantity())
        columns.append((plus - minus) / (2 * STEP))
    kinematics.set_positions(q)
    return np.stack(columns, axis=-1)


def test_tcp_jacobian_matches_finite_differences(kinematics, random_configurations):
    for q in random_configurations[:25]:
        kinematics.set_positions(q)
        J = kinematics.tcp_jacobian()
        assert J.shape == (3, 5)
        np.testing.assert_allclose(J, _central_difference(kinematics, q, kinematics.tcp_position), atol=1e-8)


def test_point_jacobians_match_finite_differences(kinematics, random_configurations):
    for q in random_configurations[:25]:
        kinematics.set_positions(q)
        J = kinematics.point_jacobians()
        assert J.shape == (6, 3, 5)
        expected = _central_difference(kinematics, q, kinematics.point_positions)
        np.testing.assert_allclose(J, expected, atol=1e-8)


def test_point_on_link_k_moves_only_with_joints_up_to_k(kinematics, random_configurations):
    # p1..p6 = link1_end, link2_end, link3_end, wrist_centre (link 4), flange and nozzle (link 6).
    links = [1, 2, 3, 4, 6, 6]
    # The joints that do move each point: p1 is on joints 1 and 2's axes
    # (static, footnote 7) and p4 on joint 4's axis.
    moved_by = [0, 2, 3, 3, 5, 5]
    for q in random_configurations[:10]:
        kinematics.set_positions(q)
        J = kinematics.point_jacobians()
        for i, link in enumerate(links):
            assert np.all(J[i][:, link:] == 0.0), f"p{i + 1} depends on joints after {link}"
            assert np.all(np.linalg.norm(J[i][:, : moved_by[i]], axis=0) > 1e-3)
            np.testing.assert_allclose(J[i][:, moved_by[i] :], 0.0, atol=1e-12)
        # p4..p6 lie on the tool axis, which joint 6 does not move; the task has no joint 6.
        P = kinematics.point_positions()
        axis = kinematics.tool_axis()
        for i in (4, 5):
            np.testing.assert_allclose(np.cross(P[i] - P[3], axis), 0.0, atol=1e-12)


def test_points_and_tcp_positions_agree(kinematics, poses):
    kinematics.set_positions(poses["q0"])
    P = kinematics.point_positions()
    axis = kinematics.tool_axis()
    np.testing.assert_allclose(P[4], P[3] + 0.05625 * axis, atol=1e-12)
    np.testing.assert_allclose(P[5], P[3] + 0.200 * axis, atol=1e-12)
    np.testing.assert_allclose(kinematics.tcp_position(), P[3] + 0.450 * axis, atol=1e-12)


def test_beta_gradient_matches_finite_differences(kinematics, random_configurations):
    checked = 0
    for q in random_configurations[:40]:
        kinematics.set_positions(q)
        beta = kinematics.beta()
        if not 0.05 < beta < np.pi - 0.05:  # beta is not differentiable at 0 and pi
            continue
        expected = _central_difference(kinematics, q, kinematics.beta)
        np.testing.assert_allclose(kinematics.beta_gradient(), expected, atol=1e-7)
        checked += 1
    assert checked >= 30


def _second_difference(kinematics, q, qdot, quantity, h=1e-4):
    """d^2/dt^2 of quantity(q + t qdot) at t = 0 (the curvature along qdot)."""
    values = []
    for step in (h, 0.0, -h):
        kinematics.set_positions(q + step * qdot)
        values.append(np.array(quantity()))
    return (values[0] - 2 * values[1] + values[2]) / h**2


def test_bias_accelerations_are_the_second_derivative_along_qdot(kinematics, random_configurations):
    """qdot^T H qdot of the points and of beta, for bound (31), against finite differences."""
    rng = np.random.default_rng(11)
    checked = 0
    for q in random_configurations[:20]:
        qdot = np.append(rng.uniform(-1, 1, 5), 0.0)
        kinematics.set_state(q, qdot)
        bias = kinematics.point_bias_accelerations().copy()
        beta, curvature = kinematics.beta(), kinematics.beta_curvature()
        expected = _second_difference(kinematics, q, qdot, kinematics.point_positions)
        np.testing.assert_allclose(bias, expected, atol=1e-5)
        if 0.05 < beta < np.pi - 0.05:
            expected = _second_difference(kinematics, q, qdot, kinematics.beta)
            assert curvature == pytest.approx(expected, abs=1e-5)
            checked += 1
    assert checked >= 15


def test_set_state_keeps_only_the_task_joints_velocities(kinematics, poses):
    kinematics.set_state(poses["q0"], np.array([0.1, 0.2, 0.3, 0.4, 0.5, 9.0]))
    np.testing.assert_array_equal(kinematics.task_velocities(), [0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_array_equal(kinematics.task_positions(), poses["q0"][:5])


def test_beta_is_the_angle_to_the_canvas_normal(kinematics, random_configurations):
    for q in random_configurations[:10]:
        kinematics.set_positions(q)
        a = kinematics.tool_axis()
        assert np.linalg.norm(a) == pytest.approx(1.0)
        assert kinematics.beta() == pytest.approx(np.arccos(np.clip(a[0], -1.0, 1.0)), abs=1e-7)


def test_beta_gradient_is_zero_at_the_apex():
    """Tool axis exactly along the canvas normal: beta = 0 has no gradient."""
    kinematics = RobotKinematics.Puma560(canvas_normal=(0.0, 0.0, 1.0))
    kinematics.set_positions(np.zeros(6))  # qz: the tool axis points straight up
    assert kinematics.beta() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(kinematics.beta_gradient(), np.zeros(5))


def test_tcp_jacobian_equals_rows_of_the_plant(kinematics, poses):
    """Only joints 1-5 are task joints; joint 6 does not move the tcp."""
    kinematics.set_positions(poses["q0"])
    assert kinematics.task_joints == ("joint1", "joint2", "joint3", "joint4", "joint5")
    full = RobotKinematics.Puma560(task_joints=[f"joint{i}" for i in range(1, 7)])
    full.set_positions(poses["q0"])
    np.testing.assert_allclose(full.tcp_jacobian()[:, :5], kinematics.tcp_jacobian(), atol=1e-15)
    np.testing.assert_allclose(full.tcp_jacobian()[:, 5], 0.0, atol=1e-15)


def test_unknown_frame_or_joint_is_one_clear_error():
    with pytest.raises(ModelError, match=r"unknown frame 'nozle' in model 'puma560'; known frames: .*nozzle"):
        RobotKinematics.Puma560(tcp_frame="nozle")
    with pytest.raises(ModelError, match="unknown frame 'elbow'"):
        RobotKinematics.Puma560(characteristic_frames=["link1_end", "elbow"])
    with pytest.raises(ModelError, match="unknown joint 'joint7' in model 'puma560'"):
        RobotKinematics.Puma560(task_joints=["joint1", "joint7"])
    with pytest.raises(ValueError, match="canvas_normal must be a finite non-zero 3-vector"):
        RobotKinematics.Puma560(canvas_normal=(0.0, 0.0, 0.0))


PLANAR_3R = """<?xml version="1.0"?>
<robot name="planar3r" xmlns:drake="http://drake.mit.edu">
  <link name="world"/>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="a" type="revolute"><parent link="world"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1"/></joint>
  <joint name="c" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1"/></joint>
  <frame name="tip" link="l3" xyz="0.3 0 0"/>
  <frame name="elbow" link="l2" xyz="0 0 0"/>
</robot>
"""


def test_works_for_another_robot(tmp_path):
    """Nothing is PUMA-specific: a planar 3R arm, tracked point at its tip."""
    path = tmp_path / "planar3r.urdf"
    path.write_text(PLANAR_3R)
    plant, instance = MakePlant(path)
    kinematics = RobotKinematics(
        plant,
        instance,
        tcp_frame="tip",
        characteristic_frames=["elbow", "tip"],
        task_joints=["a", "b", "c"],
        tool_axis=(1.0, 0.0, 0.0),
    )
    q = np.array([0.3, -0.7, 1.1])
    kinematics.set_positions(q)
    angles = np.cumsum(q)
    lengths = np.array([0.5, 0.4, 0.3])
    tip = [lengths @ np.cos(angles), lengths @ np.sin(angles), 0.0]
    np.testing.assert_allclose(kinematics.tcp_position(), tip, atol=1e-12)
    np.testing.assert_allclose(kinematics.point_positions()[0], [0.5 * np.cos(q[0]), 0.5 * np.sin(q[0]), 0])
    np.testing.assert_allclose(
        kinematics.tcp_jacobian(), _central_difference(kinematics, q, kinematics.tcp_position), atol=1e-8
    )
    assert kinematics.beta() == pytest.approx(angles[-1])


# The null space of J, eq. (5).


def _random_jacobians(count=50, m=3, n=5, seed=7):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(count, m, n))


def _rotation(theta):
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def test_pseudo_inverse_and_projector():
    for J in _random_jacobians():
        J_pinv = right_pseudo_inverse(J)
        np.testing.assert_allclose(J_pinv, np.linalg.pinv(J), atol=1e-10)
        np.testing.assert_allclose(J @ J_pinv, np.eye(3), atol=1e-10)
        N = null_space_projector(J)
        np.testing.assert_allclose(J @ N, 0.0, atol=1e-10)
        np.testing.assert_allclose(N @ N, N, atol=1e-10)
        np.testing.assert_allclose(N, N.T, atol=1e-12)
        assert np.trace(N) == pytest.approx(2.0)


def test_projector_does_not_depend_on_the_basis():
    """N = B B^T for the SVD's basis, a flipped one and a rotated one alike."""
    for k, J in enumerate(_random_jacobians()):
        B = null_space_basis(J)
        assert B.shape == (5, 2)
        np.testing.assert_allclose(B.T @ B, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(J @ B, 0.0, atol=1e-12)
        N = null_space_projector(J)
        for other in (B @ _rotation(0.1 * k), B @ np.diag([1.0, -1.0]), -B):
            np.testing.assert_allclose(other @ other.T, N, atol=1e-10)


def test_basis_aligned_with_previous_tick():
    """Given the previous basis, the new one is its closest continuation."""
    for k, J in enumerate(_random_jacobians()):
        previous = null_space_basis(J) @ _rotation(0.3 + k) @ np.diag([1.0, -1.0])
        # Same J: the aligned basis is exactly the previous one, whatever the SVD returns.
        np.testing.assert_allclose(null_space_basis(J, previous=previous), previous, atol=1e-10)


def test_aligned_basis_is_continuous_along_a_path(kinematics, poses):
    """Along a smooth joint path the aligned basis moves smoothly, step ~ dq."""
    q = poses["q0"].copy()
    kinematics.set_positions(q)
    B = null_space_basis(kinematics.tcp_jacobian())
    largest_jump = 0.0
    direction = np.array([0.3, -0.2, 0.4, 0.5, -0.6, 0.0])
    for _ in range(200):
        q = q + 1e-3 * direction
        kinematics.set_positions(q)
        B_next = null_space_basis(kinematics.tcp_jacobian(), previous=B)
        largest_jump = max(largest_jump, np.abs(B_next - B).max())
        B = B_next
    assert largest_jump < 5e-3


def test_setting_the_state_it_has_keeps_what_was_computed(poses):
    kinematics = RobotKinematics.Puma560()
    q, v = poses["q0"], np.full(6, 0.1)
    kinematics.set_state(q, v)
    version, J = kinematics.version, kinematics.tcp_jacobian()
    kinematics.set_state(q.copy(), v.copy())  # equal values, other arrays: a held sample
    assert kinematics.version == version and kinematics.tcp_jacobian() is J
    kinematics.set_state(q, 2 * v)
    assert kinematics.version == version + 1 and kinematics.tcp_jacobian() is not J
    np.testing.assert_allclose(kinematics.tcp_velocity(), J @ (2 * v)[:5], atol=1e-12)


def test_a_constraints_sigma_alone_is_its_evaluations_first_part():
    """SigmaAlong (the checks after a run) takes sigma from ``sigma(kinematics)`` where a constraint
    has it, without the Jacobians: the very values ``evaluate`` returns."""
    from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
    from sm_drake.constraints import SigmaAlong
    from sm_drake.load import LoadScenario
    from sm_drake.robot.kinematics import RobotKinematics

    constraints = ConfigurationConstraints(LoadScenario().redundancy_resolution)
    assert {type(c).__name__ for c in constraints} == {"PointPlanes", "JointLimits", "ToolCone"}
    kinematics = RobotKinematics.Puma560()
    rows = np.random.default_rng(0).uniform(-2.0, 2.0, (5, 6))
    for q in rows:
        kinematics.set_positions(q)
        for c in constraints:
            assert c.sigma(kinematics).tobytes() == c.evaluate(kinematics)[0].tobytes()
    expected = []
    for q in rows:
        kinematics.set_positions(q)
        expected.append(np.concatenate([c.evaluate(kinematics)[0] for c in constraints]))
    assert SigmaAlong(constraints, kinematics, rows).tobytes() == np.array(expected).tobytes()


def test_a_constraint_s_evaluation_names_its_parts_and_stacks_as_its_kind():
    """Workspace evaluations carry a Hessian, configuration ones a curvature: named, not by position."""
    from sm_drake.constraints import (
        ConfigurationEvaluation,
        EvaluateAll,
        JointLimits,
        PointPlanes,
        ToolCone,
        WorkspaceEvaluation,
        WorkspacePlanes,
    )

    kinematics = RobotKinematics.Puma560()
    kinematics.set_state(LoadNamedPoses()["q0"], np.full(6, 0.1))
    families = [
        PointPlanes.Walls(y_e=0.6, y_f=-0.6, points=[3, 4, 5], K=0.03),
        JointLimits(np.zeros(5), np.full(5, 5.0), 0.03),
        ToolCone(0.4, 0.03),
    ]
    n = kinematics.n
    empty = ConfigurationEvaluation(np.zeros(0), np.zeros((0, n)), np.zeros(0))
    stacked = EvaluateAll(families, kinematics, empty)
    assert isinstance(stacked, ConfigurationEvaluation)
    h = sum(len(c.names) for c in families)
    assert (
        stacked.sigma.shape == (h,) and stacked.gradient.shape == (h, n) and stacked.curvature.shape == (h,)
    )
    for c in families:
        assert isinstance(c.evaluate(kinematics), ConfigurationEvaluation)
    canvas = WorkspacePlanes.Canvas(0.07, -0.37, 0.177, -0.123, 0.03)
    p = canvas.evaluate(kinematics.tcp_position())
    assert isinstance(p, WorkspaceEvaluation) and p.hessian.shape == (4, 3, 3)
