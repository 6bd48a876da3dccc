"""The controllers a user would pick instead, for the benchmarks: QP-based resolved rates.

:class:`QpResolvedRate` solves one QP per tick (Drake ``MathematicalProgram``
with OSQP, built once and updated in place):

    min_qdot  |J qdot - p_dot_d|^2 + eps |qdot|^2,   p_dot_d = p_ref_dot + K_p (p_ref - p)
    s.t.      grad sigma_PC,i . (J qdot) <= -sigma_PC,i / K_PC,i     (the PCA's planes, on p)
              grad sigma_RR,i . qdot     <= -sigma_RR,i / K_RR,i     (the RRS's constraints)
              |qdot_i| <= qdot_max,i

the control-barrier style of NEO (Haviland & Corke, 2021) with the same
constraint objects and the same K as the sliding-mode scheme. The path runs
at lambda_dot_d: there is no speed auto-regulation. :class:`DiffIkResolvedRate`
calls Drake's ``DoDifferentialInverseKinematics`` with joint position and
velocity limits; it cannot express the plane or cone constraints.

Both take the same inputs as the sliding-mode chain (p_ref from the path
source, the sampled q and qdot) and give qdot_d to the same joint controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints, ConfigurationSigmaAlong
from sm_drake.constraints import ConfigurationEvaluation, EvaluateAll, SigmaAlong, WorkspaceEvaluation
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.plant import MakeKinematics
from sm_drake.robot_loop import AddRobotLoop
from sm_drake.run.simulate import RunToLambdaEnd
from sm_drake.scenario import JointSpeedLimits, Scenario
from sm_drake.studies.resolved_rate import DAMPING, ResolvedRate


class QpResolvedRate(ResolvedRate):
    """One OSQP QP per tick with the PCA and RRS constraints as linear inequalities.

    Args:
        kinematics: the robot's kinematics (this block sets its state).
        workspace_constraints: the PCA's constraint objects, applied to the tcp p.
        configuration_constraints: the RRS's constraint objects.
        qdot_max: joint speed limits over the task joints, rad/s.
        K_p: position gain, 1/s.
    """

    def __init__(
        self,
        kinematics: RobotKinematics,
        workspace_constraints: Sequence,
        configuration_constraints: Sequence,
        *,
        qdot_max,
        K_p: float = 20.0,
    ):
        self.workspace_constraints = tuple(workspace_constraints)
        self.configuration_constraints = tuple(configuration_constraints)
        self.names = tuple(n for c in self.workspace_constraints for n in c.names) + tuple(
            n for c in self.configuration_constraints for n in c.names
        )
        h_pc = sum(len(c.names) for c in self.workspace_constraints)
        h_rr = sum(len(c.names) for c in self.configuration_constraints)
        super().__init__(
            kinematics,
            K_p,
            [("sigma_pc", h_pc, "m"), ("sigma_rr", h_rr, "m, 1 or rad"), ("status", None, "1")],
        )
        n = kinematics.n
        self._K_pc = np.concatenate([c.K for c in self.workspace_constraints]) if h_pc else np.zeros(0)
        self._K_rr = np.concatenate([c.K for c in self.configuration_constraints]) if h_rr else np.zeros(0)
        self._empty_pc = WorkspaceEvaluation(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)))
        self._empty_rr = ConfigurationEvaluation(np.zeros(0), np.zeros((0, n)), np.zeros(0))
        self._prog = MathematicalProgram()
        self._v = self._prog.NewContinuousVariables(n, "qdot")
        self._cost = self._prog.AddQuadraticCost(np.eye(n), np.zeros(n), self._v)
        rows = max(1, h_pc + h_rr)
        self._rows = h_pc + h_rr
        self._linear = self._prog.AddLinearConstraint(
            np.zeros((rows, n)), np.full(rows, -np.inf), np.zeros(rows), self._v
        )
        qdot_max = np.broadcast_to(np.asarray(qdot_max, dtype=float), (n,))
        self._prog.AddBoundingBoxConstraint(-qdot_max, qdot_max, self._v)
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        self._options.SetOption(OsqpSolver.id(), "polishing", 0)
        self._options.SetOption(OsqpSolver.id(), "verbose", 0)
        self._guess = np.zeros(n)
        self._sigma_rr = self._G_rr = None

    def _on_new_sample(self):
        self._sigma_rr, self._G_rr, _ = EvaluateAll(
            self.configuration_constraints, self._kinematics, self._empty_rr
        )

    def _solve(self, kinematics, q, qdot, p_dot_d, s):
        n = kinematics.n
        J = kinematics.tcp_jacobian()
        self._cost.evaluator().UpdateCoefficients(2 * (J.T @ J + DAMPING * np.eye(n)), -2 * J.T @ p_dot_d)
        sigma_pc, G_pc, _ = EvaluateAll(self.workspace_constraints, kinematics.tcp_position(), self._empty_pc)
        A = np.vstack([G_pc @ J, self._G_rr]) if self._rows else np.zeros((1, n))
        ub = (
            np.concatenate([-sigma_pc / self._K_pc, -self._sigma_rr / self._K_rr])
            if self._rows
            else np.zeros(1)
        )
        self._linear.evaluator().UpdateCoefficients(A, np.full(len(ub), -np.inf), ub)
        result = self._solver.Solve(self._prog, self._guess, self._options)
        at = self._at
        s[at["sigma_pc"]] = sigma_pc
        s[at["sigma_rr"]] = self._sigma_rr
        s[at["status"]] = 0.0 if result.is_success() else 1.0
        if not result.is_success():
            return np.zeros(n)  # stop rather than command garbage
        self._guess = result.GetSolution(self._v)
        return self._guess


class DiffIkResolvedRate(ResolvedRate):
    """Drake's DoDifferentialInverseKinematics: position-only task, joint position and speed limits.

    It has no way to take the plane or orientation constraints (Python
    cannot add custom linear velocity constraints to it).
    """

    def __init__(
        self, kinematics: RobotKinematics, *, q_lower, q_upper, qdot_max, period: float, K_p: float = 20.0
    ):
        super().__init__(kinematics, K_p, [("status", None, "1")])
        n = kinematics.n
        self._parameters = DifferentialInverseKinematicsParameters(n, n)
        self._parameters.set_time_step(period)
        self._parameters.set_joint_position_limits((np.asarray(q_lower, float), np.asarray(q_upper, float)))
        qdot_max = np.broadcast_to(np.asarray(qdot_max, dtype=float), (n,))
        self._parameters.set_joint_velocity_limits((-qdot_max, qdot_max))
        self._parameters.set_joint_centering_gain(np.zeros((n, n)))

    def _solve(self, kinematics, q, qdot, p_dot_d, s):
        task = self._task
        result = DoDifferentialInverseKinematics(
            kinematics.task_positions(), qdot[task], p_dot_d, kinematics.tcp_jacobian(), self._parameters
        )
        ok = result.status == DifferentialInverseKinematicsStatus.kSolutionFound
        s[self._at["status"]] = 0.0 if ok else 1.0
        return (
            np.asarray(result.joint_velocities).ravel()
            if result.joint_velocities is not None
            else np.zeros(kinematics.n)
        )


@dataclass
class BaselineResult:
    """A baseline's run on a scenario: signals per tick and what the benchmark reports."""

    kind: str
    t: np.ndarray
    signals: dict[str, np.ndarray]  # the controller's signals (qdot_d, p, e_p, p_dot_d, solve_time, ...)
    lam: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    task_time: float | None
    wall_time: float
    names: tuple[str, ...]
    configuration_sigma: np.ndarray  # every RRS constraint at the true q, (ticks, h)
    workspace_sigma: np.ndarray  # every PCA constraint at the true tcp, (ticks, h)


def MakeBaselineDiagram(scenario: Scenario, kind: str):
    """The robot loop of the scenario with ``kind`` ("qp", "diffik" or "mink", the peers extra's
    :class:`~sm_drake.studies.mink_peer.MinkResolvedRate`) in place of Fig. 1's chain.

    lambda runs at lambda_dot_d (no speed auto-regulation).
    """
    builder = DiagramBuilder()
    loop = AddRobotLoop(builder, scenario)
    kinematics = MakeKinematics(scenario.robot, loop.control_plant, loop.control_robot)
    nv = loop.plant.num_velocities(loop.robot)
    qdot_max = JointSpeedLimits(scenario.limits, nv)[kinematics.task_velocity_indices]
    K_p = scenario.kinematic_controller.K_p
    if kind == "qp":
        controller = QpResolvedRate(
            kinematics,
            WorkspaceConstraints(scenario.path_conditioning),
            ConfigurationConstraints(scenario.redundancy_resolution),
            qdot_max=qdot_max,
            K_p=K_p,
        )
    elif kind == "diffik":
        plant = loop.control_plant
        task = kinematics.task_velocity_indices
        controller = DiffIkResolvedRate(
            kinematics,
            q_lower=plant.GetPositionLowerLimits()[task],
            q_upper=plant.GetPositionUpperLimits()[task],
            qdot_max=qdot_max,
            period=scenario.simulation.algorithm_period,
            K_p=K_p,
        )
    elif kind == "mink":
        from sm_drake.studies.mink_peer import MinkResolvedRate  # the optional peers extra

        controller = MinkResolvedRate(kinematics, scenario)
    else:
        raise ValueError(f"unknown baseline {kind!r}: expected qp, diffik or mink")
    builder.AddNamedSystem(f"{kind}_resolved_rate", controller)
    rate = builder.AddNamedSystem(
        "lambda_dot_d", ConstantVectorSource([scenario.speed_auto_regulation.lambda_dot_d])
    )
    connect = builder.Connect
    connect(rate.get_output_port(), loop.path_source.GetInputPort("lambda_dot"))
    connect(loop.path_source.GetOutputPort("p_ref"), controller.GetInputPort("p_ref"))
    connect(loop.path_source.GetOutputPort("p_ref_dot"), controller.GetInputPort("p_ref_dot"))
    connect(loop.sensor_hold.GetOutputPort("q"), controller.GetInputPort("q"))
    connect(loop.sensor_hold.GetOutputPort("qdot"), controller.GetInputPort("qdot"))
    connect(controller.GetOutputPort("qdot_d"), loop.qdot_d_input())
    T = scenario.simulation.algorithm_period
    loggers = {
        "controller": LogVectorOutput(controller.GetOutputPort("signals"), builder, publish_period=T),
        "path_source": LogVectorOutput(loop.path_source.GetOutputPort("signals"), builder, publish_period=T),
        "robot": LogVectorOutput(loop.plant.get_state_output_port(loop.robot), builder, publish_period=T),
    }
    return builder.Build(), loop, controller, kinematics, loggers


def SimulateBaseline(scenario: Scenario, kind: str) -> BaselineResult:
    """Runs a baseline through the scenario, as ``simulate`` runs the sliding-mode scheme."""
    diagram, loop, controller, kinematics, loggers = MakeBaselineDiagram(scenario, kind)
    context, wall_time = RunToLambdaEnd(diagram, loop, scenario)
    logs = {name: logger.FindLog(context) for name, logger in loggers.items()}
    t = logs["controller"].sample_times().copy()
    signals = controller.signal_layout.unpack(logs["controller"].data().T.copy())
    lam = loop.path_source.signal_layout.unpack(logs["path_source"].data().T.copy())["lambda"]
    state = logs["robot"].data().T
    nq = loop.plant.num_positions(loop.robot)
    reached = np.flatnonzero(lam >= loop.path_source.lambda_end)
    q = state[:, :nq]
    rrs = ConfigurationConstraints(scenario.redundancy_resolution)
    sigma_rr = ConfigurationSigmaAlong(rrs, kinematics, q)
    sigma_pc = SigmaAlong(WorkspaceConstraints(scenario.path_conditioning), kinematics, q, workspace=True)
    return BaselineResult(
        kind=kind,
        t=t,
        signals=signals,
        lam=lam,
        q=state[:, :nq].copy(),
        qdot=state[:, nq:].copy(),
        task_time=float(t[reached[0]]) if len(reached) else None,
        wall_time=wall_time,
        names=tuple(n for c in rrs for n in c.names),
        configuration_sigma=sigma_rr,
        workspace_sigma=sigma_pc,
    )
