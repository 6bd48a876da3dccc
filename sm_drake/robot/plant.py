"""The simulated robot: a MultibodyPlant of the scenario's model, at its q(0) by default.

``AddRobotPlant(builder, config)`` adds the plant and its SceneGraph to a
builder (or, with no builder, makes them outside any diagram: the model an
offline run only draws), checks q0 and qdot0 against the model and makes q0
the plant's default positions, so a context the diagram creates starts there.
The robot a scheme drives, online or Section 6's integrator, is added by
:func:`sm_drake.robot_loop.AddRobot`, which uses it. (MultibodyPlant
keeps no default velocities: a nonzero qdot0 is set in the simulator's
context, :meth:`sm_drake.diagram.TrackingHandles.SetInitialState`.)
"""

from __future__ import annotations

import warnings

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from sm_drake.naming import CheckPrefix
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import AddModel, MakePlant, ModelError, RobotBasePose
from sm_drake.scenario import BasePoseTransform, CheckRobotConfig, RobotConfig, ScenarioError, ScenarioWarning

_NOT_FINALIZED = "the robot's plant must be finalized before the scheme is added to it"


def AddRobotPlant(builder, config: RobotConfig, *, where: str = "robot", prefix: str = ""):
    """Adds the robot of ``config`` (continuous plant, time_step = 0) with its SceneGraph, named ``plant``.

    Every joint must have an actuator (the joint controller drives them all).
    ``prefix`` (:func:`sm_drake.naming.CheckPrefix`) goes before both systems'
    names: ``left/plant`` and ``left/scene_graph`` for ``"left/"``. With
    ``builder`` None the plant and its SceneGraph are in no diagram (a model
    to draw and to compute with, as an offline run's).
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
    if builder is None:
        scene_graph = SceneGraph()
        plant = MultibodyPlant(time_step=0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name(f"{prefix}plant")
    scene_graph.set_name(f"{prefix}scene_graph")
    robot = AddModel(
        plant, config.model, packages=config.packages, base_pose=BasePoseTransform(config.base_pose)
    )
    plant.Finalize()
    _FitRobot(config, plant, robot, where)
    return plant, robot, scene_graph


def UseRobot(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> None:
    """Makes ``robot`` of a finalized ``plant`` (yours, or :func:`AddRobotPlant`'s) the robot of ``config``.

    Checks that the joint controller can drive it (an actuator per joint) and
    q0 and qdot0 against it, and makes q0 its default positions.

    Raises:
        ScenarioError: the plant is not finalized, or the robot does not fit ``config``.
    """
    if not plant.is_finalized():
        raise ScenarioError(_NOT_FINALIZED)
    CheckRobotConfig(config, where)
    _FitRobot(config, plant, robot, where)


def _FitRobot(config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str) -> None:
    """:func:`UseRobot` on a checked ``config``: the robot against it, q0 its default positions."""
    actuated, nv = plant.num_actuated_dofs(robot), plant.num_velocities(robot)
    if actuated != nv:
        driven = {plant.get_joint_actuator(i).joint().index() for i in plant.GetJointActuatorIndices(robot)}
        bare = [
            plant.get_joint(i).name()
            for i in plant.GetJointIndices(robot)
            if plant.get_joint(i).num_velocities() > 0 and plant.get_joint(i).index() not in driven
        ]
        raise ScenarioError(
            f"{where}.model {config.model}: {actuated} actuated joints of {nv} (no actuator: "
            f"{', '.join(bare)}); the joint controller drives every joint: give each one an actuator "
            "(a <transmission> in URDF)"
        )
    CheckStateAgainstModel(config, plant, robot, where)
    CheckNamesAgainstModel(config, plant, robot, where)
    CheckInertias(config, plant, robot, where)
    plant.SetDefaultPositions(robot, np.asarray(config.q0, dtype=float))


def MakeRobotModel(
    config: RobotConfig, X_WB: RigidTransform | None = None
) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """The controller's model of the robot: ``config.model`` with ``config.packages``, at
    ``config.base_pose`` (or with its base body at ``X_WB`` in the world, m, rad), finalized."""
    return MakePlant(
        config.model, packages=config.packages, base_pose=BasePoseTransform(config.base_pose), X_WB=X_WB
    )


def MakeYourRobotModel(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """The controller's model of ``robot`` of your finalized ``plant``: ``config.model`` with its base
    body where your plant welds the robot's (X_WB from your plant's default context).

    Raises:
        ScenarioError: the robot's base is not welded to the world; ``config.model`` holds other
            joints than your robot; or ``config.base_pose`` (other than the identity) puts the base
            elsewhere than your plant does.
    """
    if not plant.is_finalized():
        raise ScenarioError(_NOT_FINALIZED)
    try:
        X_WB = RobotBasePose(plant, robot)
    except ModelError as error:
        raise ScenarioError(f"the robot of your plant: {error}") from None
    control_plant, control_robot = MakeRobotModel(config, X_WB=X_WB)
    theirs, ours = _JointList(plant, robot), _JointList(control_plant, control_robot)
    if theirs != ours:
        raise ScenarioError(
            f"{where}.model {config.model} holds joints {_JointText(ours)}, the robot of your plant "
            f"{_JointText(theirs)}: give {where}.model the file your plant's robot was parsed from"
        )
    if X_WB is None:  # no base body: the first joint from the world must be where the file puts it
        name = theirs[0][0]
        poses = [
            p.GetJointByName(name, r).frame_on_parent().CalcPoseInWorld(p.CreateDefaultContext())
            for p, r in ((plant, robot), (control_plant, control_robot))
        ]
        if not poses[0].IsNearlyEqualTo(poses[1], 1e-9):
            raise ScenarioError(
                f"the robot of your plant: its first joint {name!r} moves from the world at "
                f"{_TransformText(poses[0])}, {where}.model at {_TransformText(poses[1])}: give the robot a "
                "base link to place it"
            )
    if not config.base_pose.IsIdentity():
        stated_plant, stated_robot = MakeRobotModel(config)
        X_stated = RobotBasePose(stated_plant, stated_robot)
        if not X_stated.IsNearlyEqualTo(X_WB, 1e-9):
            stated = _PoseText(config.base_pose.translation, config.base_pose.rpy)
            raise ScenarioError(
                f"{where}.base_pose = {stated} puts the base at {_TransformText(X_stated)}, your plant at "
                f"{_TransformText(X_WB)}: leave "
                f"{where}.base_pose out (your plant's pose is used) or make them agree"
            )
    return control_plant, control_robot


def _JointList(plant: MultibodyPlant, robot: ModelInstanceIndex) -> list[tuple[str, int, int]]:
    """(name, positions, velocities) of the joints that move, in the robot's position order."""
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(robot)]
    moving = sorted((j for j in joints if j.num_velocities() > 0), key=lambda j: j.position_start())
    return [(j.name(), j.num_positions(), j.num_velocities()) for j in moving]


def _JointText(joints: list[tuple[str, int, int]]) -> str:
    positions = sum(nq for _, nq, _ in joints)
    shown = ", ".join(name for name, _, _ in joints[:8]) + (", ..." if len(joints) > 8 else "")
    return f"[{shown}] ({positions} positions)"


def _PoseText(translation, rpy) -> str:
    def numbers(values) -> str:
        return ", ".join(f"{float(x):.4g}" for x in values)

    return f"{{translation: [{numbers(translation)}] m, rpy: [{numbers(rpy)}] rad}}"


def _TransformText(X: RigidTransform) -> str:
    return _PoseText(X.translation(), RollPitchYaw(X.rotation()).vector())


def CheckNamesAgainstModel(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> None:
    """The frames and joints ``config`` names (tcp_frame, characteristic_frames, task_joints) are the model's.

    Raises:
        ScenarioError: one line naming the field, the name and what the model has.
    """
    frames = sorted({plant.get_frame(i).name() for i in plant.GetFrameIndices(robot)} - {""})
    for field_name, names in (
        ("tcp_frame", [config.tcp_frame]),
        ("characteristic_frames", config.characteristic_frames),
    ):
        for name in names:
            if not plant.HasFrameNamed(name, robot):
                raise ScenarioError(
                    f"{where}.{field_name}: {config.model} has no frame {name!r}; "
                    f"its frames: {', '.join(frames)}"
                )
    joints = [
        plant.get_joint(i).name() for i in plant.GetJointIndices(robot) if plant.get_joint(i).num_velocities()
    ]
    for name in config.task_joints:
        if not plant.HasJointNamed(name, robot):
            raise ScenarioError(
                f"{where}.task_joints: {config.model} has no joint {name!r}; its joints: {', '.join(joints)}"
            )


def CheckInertias(
    config: RobotConfig, plant: MultibodyPlant, robot: ModelInstanceIndex, where: str = "robot"
) -> None:
    """The robot's mass matrix at q0 is positive definite: every joint moves some mass or inertia.

    A URDF link without ``<inertial>`` is massless in Drake; one at the end of a
    chain makes the mass matrix singular, and the simulated robot would fail at
    t = 0. The message names the joint most in the singular direction and the
    links it moves that have no mass.

    Raises:
        ScenarioError: the mass matrix is singular at q0.
    """
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, np.asarray(config.q0, dtype=float))
    rows = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities())).astype(int)
    M = plant.CalcMassMatrix(context)[np.ix_(rows, rows)]
    eigenvalues, eigenvectors = np.linalg.eigh(M)
    if eigenvalues.size and eigenvalues[0] > 1e-12 * max(eigenvalues[-1], 1e-300):
        return
    velocity = rows[int(np.argmax(np.abs(eigenvectors[:, 0])))]  # the one most in the singular direction
    joint = next(
        plant.get_joint(i)
        for i in plant.GetJointIndices(robot)
        if plant.get_joint(i).velocity_start()
        <= velocity
        < plant.get_joint(i).velocity_start() + plant.get_joint(i).num_velocities()
    )
    moved = plant.GetBodiesKinematicallyAffectedBy([joint.index()])
    massless = [plant.get_body(i).name() for i in moved if not plant.get_body(i).default_mass() > 0]
    links = (
        f"links without mass: {', '.join(massless)}"
        if massless
        else "no link moved by it has inertia about it"
    )
    raise ScenarioError(
        f"{where}.model {config.model}: the mass matrix is singular, joint {joint.name()!r} moves no inertia "
        f"({links}); "
        "give each moving link an <inertial> with mass and inertia > 0"
    )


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
