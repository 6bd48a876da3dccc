"""The checks of the sections no block owns (the name, the robot, the limits, the simulation), and
the Drake values those sections stand for (:func:`BasePoseTransform`, :func:`JointSpeedLimits`,
:func:`PlantSimulatorConfig`)."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from sm_drake.scenario.checker import _NAME, _NAME_EXPECTED, Checker, _finite
from sm_drake.scenario.config import BasePose, LimitsConfig, RobotConfig, SimulationConfig

# What a run can do, and what the validation holds every scenario to:
MAX_TICKS = 2_000_000  # duration_max / algorithm_period
MIN_TICKS_PER_PATH = 100  # (lambda_end - lambda_start) / (lambda_dot_d T)
MAX_JOINT_SPEED = 100.0  # rad/s, |qdot0|: no industrial joint comes near it
MIN_ACCURACY = 1e-10  # the plant's integrator: at 1e-15 a run is 17 times slower, at 1e-100 Drake gives up


def CheckName(name: str, where: str = "name") -> None:
    """A scenario's name: also the default log's file name."""
    Checker().name(where, name)


def CheckSimulationConfig(sim: SimulationConfig, where: str = "simulation") -> None:
    """The run's periods and durations (the algorithm period every block runs at)."""
    c = Checker()
    c.positive(f"{where}.algorithm_period", sim.algorithm_period, "s")
    T = float(sim.algorithm_period)
    c.positive(f"{where}.duration_max", sim.duration_max, "s")
    c.require(
        f"{where}.duration_max",
        sim.duration_max,
        sim.duration_max / T <= MAX_TICKS,
        f"at most {MAX_TICKS:,} ticks of {where}.algorithm_period = {T:g} s "
        f"(about {MAX_TICKS * 200e-6 / 60:.0f} minutes of computing at 200 us a tick)",
    )
    c.at_least(f"{where}.trap_time", sim.trap_time, 0, "a number >= 0 (s; 0 turns trap detection off)")
    c.require(
        f"{where}.integrator_accuracy",
        sim.integrator_accuracy,
        _finite(sim.integrator_accuracy) and MIN_ACCURACY <= float(sim.integrator_accuracy) < 1,
        f"a number in [{MIN_ACCURACY:g}, 1) (finer asks more of double precision than it holds)",
    )
    schemes = GetIntegrationSchemes()
    c.require(
        f"{where}.integration_scheme",
        sim.integration_scheme,
        sim.integration_scheme in schemes,
        f"one of Drake's integration schemes: {', '.join(schemes)}",
    )
    c.at_least(f"{where}.transient", sim.transient, 0, "a number >= 0 (s)")


def PlantSimulatorConfig(sim: SimulationConfig) -> SimulatorConfig:
    """The Drake ``SimulatorConfig`` a run applies (``ApplySimulatorConfig``): the plant's scheme,
    steps of at most the algorithm period, the accuracy for a scheme that controls its error."""
    return SimulatorConfig(
        integration_scheme=sim.integration_scheme,
        max_step_size=sim.algorithm_period,
        accuracy=sim.integrator_accuracy,
        use_error_control=True,  # Drake's fixed-step schemes ignore it
    )


def CheckRobotConfig(robot: RobotConfig, where: str = "robot") -> None:
    """The robot's fields that need no model (its sizes are checked once the model is loaded)."""
    c = Checker()
    BasePoseTransform(robot.base_pose, f"{where}.base_pose")
    for name, folder in robot.packages.items():
        c.require(
            f"{where}.packages.{name}",
            folder,
            name != "sm_drake",
            "a name of your own (sm_drake is sm-drake's)",
        )
        c.require(
            f"{where}.packages", name, bool(_NAME.fullmatch(str(name))), f"package names of {_NAME_EXPECTED}"
        )
        c.require(f"{where}.packages.{name}", folder, bool(str(folder)), "a folder")
    c.vector(f"{where}.q0", robot.q0, None, "rad")
    c.vector(f"{where}.qdot0", robot.qdot0, None, "rad/s")
    c.vector(f"{where}.tool_axis", robot.tool_axis, 3, "1", nonzero=True)
    c.require(f"{where}.task_joints", robot.task_joints, len(robot.task_joints) > 0, "at least one joint")
    for name in ("task_joints", "characteristic_frames"):
        names = getattr(robot, name)
        c.require(f"{where}.{name}", names, len(set(names)) == len(names), "names given once each")
    c.require(
        f"{where}.qdot0",
        robot.qdot0,
        all(_finite(x) and abs(float(x)) <= MAX_JOINT_SPEED for x in robot.qdot0),
        f"speeds of at most {MAX_JOINT_SPEED:g} rad/s",
    )


def BasePoseTransform(pose: BasePose, where: str = "robot.base_pose") -> RigidTransform:
    """``pose`` as Drake's ``RigidTransform`` (the rigid motion of the model as its file writes it, m, rad).

    Raises:
        ScenarioError: ``translation`` or ``rpy`` is not 3 finite numbers.
    """
    c = Checker()
    c.vector(f"{where}.translation", pose.translation, 3, "m")
    c.vector(f"{where}.rpy", pose.rpy, 3, "rad")
    return RigidTransform(
        RollPitchYaw(np.asarray(pose.rpy, dtype=float)), np.asarray(pose.translation, dtype=float)
    )


def CheckLimitsConfig(limits: LimitsConfig, where: str = "limits") -> None:
    """That ``qdot_max`` is a list of numbers (its count against the robot: :func:`JointSpeedLimits`).

    The limits' values (> 0) are the rules of the SAA's constraints, which take them
    (:class:`sm_drake.constraints.WorkspaceSpeed`, :class:`~sm_drake.constraints.JointSpeed`).
    """
    Checker().vector(f"{where}.qdot_max", limits.qdot_max, None, "rad/s")


def JointSpeedLimits(limits: LimitsConfig, num_velocities: int, where: str = "limits") -> np.ndarray:
    """``limits.qdot_max`` for every velocity of the robot, rad/s: the one place it is read.

    Raises:
        ScenarioError: a bad value, or neither one speed nor one per velocity.
    """
    CheckLimitsConfig(limits, where)
    qdot_max = np.asarray(limits.qdot_max, dtype=float)
    Checker().require(
        f"{where}.qdot_max",
        limits.qdot_max,
        qdot_max.size in (1, num_velocities),
        f"one speed, or {num_velocities}, one per velocity of the robot (rad/s)",
    )
    return np.broadcast_to(qdot_max.ravel(), (num_velocities,)).copy()
