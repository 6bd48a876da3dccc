"""The simulated robot: a MultibodyPlant of the scenario's model, at its q(0) by default.

``AddRobot(builder, config)`` adds the plant and its SceneGraph to a builder,
checks q0 and qdot0 against the model and makes q0 the plant's default
positions, so a context the diagram creates starts there. (MultibodyPlant
keeps no default velocities: a nonzero qdot0 is set in the simulator's
context, :meth:`sm_drake.diagram.TrackingHandles.SetInitialState`.)
"""

from __future__ import annotations

import warnings

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from sm_drake.naming import CheckPrefix
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import AddModel
from sm_drake.scenario import CheckRobotConfig, RobotConfig, ScenarioError, ScenarioWarning


def AddRobot(builder, config: RobotConfig, *, where: str = "robot", prefix: str = ""):
    """Adds the robot of ``config`` (continuous plant, time_step = 0) with its SceneGraph, named ``plant``.

    Every joint must have an actuator (the joint controller drives them all).
    ``prefix`` (:func:`sm_drake.naming.CheckPrefix`) goes before both systems'
    names: ``left/plant`` and ``left/scene_graph`` for ``"left/"``.
    Returns (plant, robot instance, scene_graph).

    Raises:
        ScenarioError: a field of ``config`` is wrong for the model; the message names it.
        ModelError: the model cannot be loaded.
        ValueError: a bad ``prefix``.

    Warns:
        ScenarioWarning: q0 outside the model's joint limits.
    """
    CheckRobotConfig(config, where)  # before the model is parsed: a bad list is said first
    CheckPrefix(prefix)
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name(f"{prefix}plant")
    scene_graph.set_name(f"{prefix}scene_graph")
    robot = AddModel(plant, config.model)
    plant.Finalize()
    UseRobot(config, plant, robot, where)
    return plant, robot, scene_graph


def UseRobot(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> None:
    """Makes ``robot`` of a finalized ``plant`` (yours, or :func:`AddRobot`'s) the robot ``config`` describes.

    Checks that the joint controller can drive it (an actuator per joint) and
    q0 and qdot0 against it, and makes q0 its default positions.

    Raises:
        ScenarioError: the plant is not finalized, or the robot does not fit ``config``.
    """
    if not plant.is_finalized():
        raise ScenarioError("the robot's plant must be finalized before the scheme is added to it")
    CheckRobotConfig(config, where)
    actuated, nv = plant.num_actuated_dofs(robot), plant.num_velocities(robot)
    if actuated != nv:
        raise ScenarioError(
            f"{where}.model {config.model}: {actuated} actuated joints of {nv}; the joint "
            "controller drives every joint: give each one an actuator (a <transmission> in URDF)"
        )
    CheckStateAgainstModel(config, plant, robot, where)
    plant.SetDefaultPositions(robot, np.asarray(config.q0, dtype=float))


def CheckStateAgainstModel(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> None:
    """q0 and qdot0 against the model: their sizes (errors) and the joint limits (warnings)."""
    nq, nv = plant.num_positions(robot), plant.num_velocities(robot)
    q0, qdot0 = config.q0, config.qdot0
    model = plant.GetModelInstanceName(robot)
    if len(q0) != nq:
        raise ScenarioError(f"{where}.q0 = {q0!r}: expected {nq} angles, one per position of {model!r}")
    if len(qdot0) != nv:
        raise ScenarioError(f"{where}.qdot0 = {qdot0!r}: expected {nv} speeds, one per velocity of {model!r}")
    # Where each of the plant's positions sits in the robot's q.
    in_robot = {
        int(p): i for i, p in enumerate(plant.GetPositionsFromArray(robot, np.arange(plant.num_positions())))
    }
    for index in plant.GetJointIndices(robot):
        joint = plant.get_joint(index)
        for k in range(joint.num_positions()):
            i = in_robot[joint.position_start() + k]
            low, high = joint.position_lower_limits()[k], joint.position_upper_limits()[k]
            if not low <= q0[i] <= high:
                limits = f"[{low:.4f}, {high:.4f}]"
                message = f"{where}.q0[{i}] = {q0[i]} is outside {joint.name()}'s limits {limits} rad"
                warnings.warn(ScenarioWarning(message), stacklevel=3)


def MakeKinematics(
    config: RobotConfig, plant: MultibodyPlant, instance: ModelInstanceIndex
) -> RobotKinematics:
    """The robot's kinematics as ``config`` defines it (tracked point, characteristic points, task
    joints, tool axis), on ``plant``."""
    return RobotKinematics(
        plant,
        instance,
        tcp_frame=config.tcp_frame,
        characteristic_frames=config.characteristic_frames,
        task_joints=config.task_joints,
        tool_axis=config.tool_axis,
    )
