"""The robot a scheme drives, and what every controller of it shares.

``AddRobot(builder, scenario)`` is the one way to add the robot: online, the
simulated plant (a MultibodyPlant with its SceneGraph, or yours) under the
5 ms joint controller; with ``offline=True``, Section 6's integrator robot
(``sm_drake.blocks.kinematic_robot``), the offline execution that makes a
plan. ``AddRobotLoop`` adds it with the path source and the 5 ms sensors:
the part every controller shares, the scheme of Fig. 1
(:func:`sm_drake.diagram.AddTrackingControl`) and the QP baselines
(``sm_drake.studies.baselines``). Both return handles by role (:class:`Robot`,
:class:`RobotLoop`), never systems to look up by index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from sm_drake.blocks.joint_controller import AddJointController, JointController
from sm_drake.blocks.kinematic_robot import AddKinematicRobot, KinematicRobot
from sm_drake.blocks.path_source import AddPathSource, PathSource
from sm_drake.blocks.sensor_hold import AddSensorHold, SensorHold
from sm_drake.naming import CheckPrefix
from sm_drake.robot.plant import AddRobotPlant, MakeRobotModel, MakeYourRobotModel, UseRobot
from sm_drake.scenario import PerturbationConfig, Scenario


@dataclass
class Robot:
    """The robot a scheme drives, by role (:func:`AddRobot`).

    Online, the simulated plant driven by the joint controller; offline
    (Section 6), the integrator ``kinematic_robot``, and ``plant`` a model of
    the robot that is only drawn (it is not in the diagram).
    """

    plant: MultibodyPlant
    robot: ModelInstanceIndex
    scene_graph: object
    control_plant: MultibodyPlant  # the controller's own model of the robot
    control_robot: ModelInstanceIndex
    joint_controller: JointController | None  # online
    kinematic_robot: KinematicRobot | None  # offline

    def state_port(self):
        """The robot's true state [q; qdot]."""
        if self.kinematic_robot is not None:
            return self.kinematic_robot.GetOutputPort("state")
        return self.plant.get_state_output_port(self.robot)

    def body_poses_port(self):
        """Every body's pose in the world, indexed by BodyIndex of ``plant``."""
        if self.kinematic_robot is not None:
            return self.kinematic_robot.GetOutputPort("body_poses")
        return self.plant.get_body_poses_output_port()

    def qdot_d_input(self):
        """Where the controller's desired joint velocities go."""
        if self.kinematic_robot is not None:
            return self.kinematic_robot.GetInputPort("qdot_d")
        return self.joint_controller.GetInputPort("qdot_d")

    def SetInitialState(self, root_context, q, qdot) -> None:
        """Sets the robot's state in the simulator's ``root_context``."""
        if self.kinematic_robot is not None:
            robot = self.kinematic_robot
            robot.SetState(robot.GetMyMutableContextFromRoot(root_context), q, qdot)
            return
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositions(plant_context, self.robot, np.asarray(q, dtype=float))
        self.plant.SetVelocities(plant_context, self.robot, np.asarray(qdot, dtype=float))


@dataclass
class RobotLoop(Robot):
    """What every controller of the robot shares: the robot, the path, the sensors (:func:`AddRobotLoop`)."""

    path_source: PathSource
    sensor_hold: SensorHold


def AddRobot(
    builder: DiagramBuilder,
    scenario: Scenario,
    *,
    offline: bool = False,
    plant=None,
    robot=None,
    scene_graph=None,
    prefix: str = "",
) -> Robot:
    """Adds the robot a scheme drives: the one way to add it, online or offline.

    Online (the default), the robot is the simulated plant, continuous
    (time_step = 0), under the 5 ms joint controller, wired both ways; the
    controller has its own model of the robot for kinematics and inverse
    dynamics (``control_plant``), off by ``scenario.perturbation``. The plant
    is the scenario's, on a plant of its own
    (:func:`sm_drake.robot.plant.AddRobotPlant`), or ``robot`` of your
    finalized ``plant`` (already in ``builder``, e.g. beside a cell of your
    own): the controller's model of it is then ``scenario.robot.model`` (with
    ``robot.packages``) with its base where your plant welds the robot's
    (:func:`sm_drake.robot.plant.MakeYourRobotModel`): it must be the file your
    robot was parsed from, and a ``robot.base_pose`` other than the identity
    must agree with your plant. ``scene_graph``: the plant's SceneGraph, for
    the scene log and Meshcat (default: the builder's system named
    ``<prefix>scene_graph``, else ``scene_graph``, as
    ``AddMultibodyPlantSceneGraph`` names it).

    Offline, the robot is the integrator of Section 6 (:class:`KinematicRobot`,
    sampling qdot_d every ``joint_controller.period``) and ``plant`` a model of
    it that is only drawn (in no diagram); ``scenario.perturbation`` describes
    the real robot, which a plan cannot know, and is not applied.

    ``prefix`` goes before the name of every system added
    (:func:`sm_drake.naming.CheckPrefix`). Left open: ``qdot_d_input()``.

    Raises:
        ScenarioError: a field of the scenario is wrong; the message names it.
        ValueError: a bad ``prefix``, or ``plant`` without ``robot`` (or offline with either).
    """
    CheckPrefix(prefix)
    if offline and (plant is not None or robot is not None):
        raise ValueError("an offline run's robot is Section 6's integrator; it drives no plant of yours")
    if (plant is None) != (robot is None):
        raise ValueError("give both plant and robot (its model instance), or neither")
    config, jc = scenario.robot, scenario.joint_controller
    if plant is None:
        plant, robot, scene_graph = AddRobotPlant(None if offline else builder, config, prefix=prefix)
        control_plant, control_robot = MakeRobotModel(config)
    else:
        control_plant, control_robot = MakeYourRobotModel(config, plant, robot)  # first: same robot?
        UseRobot(config, plant, robot)
        for name in dict.fromkeys((f"{prefix}scene_graph", "scene_graph")):
            if scene_graph is None and builder.HasSubsystemNamed(name):
                scene_graph = builder.GetSubsystemByName(name)
    if offline:
        kinematic_robot = AddKinematicRobot(
            builder, plant, robot, config, period=jc.period, name=f"{prefix}kinematic_robot"
        )
        return Robot(plant, robot, scene_graph, control_plant, control_robot, None, kinematic_robot)
    joints = AddJointController(
        builder,
        jc,
        control_plant,
        control_robot,
        perturbation=scenario.perturbation,
        name=f"{prefix}joint_controller",
    )
    builder.Connect(plant.get_state_output_port(robot), joints.GetInputPort("state"))
    builder.Connect(joints.GetOutputPort("tau"), plant.get_actuation_input_port(robot))
    return Robot(plant, robot, scene_graph, control_plant, control_robot, joints, None)


def AddRobotLoop(
    builder: DiagramBuilder,
    scenario: Scenario,
    *,
    offline: bool = False,
    plant=None,
    robot=None,
    scene_graph=None,
    path=None,
    prefix: str = "",
) -> RobotLoop:
    """Adds the robot (:func:`AddRobot`, with the same arguments), the path source and the 5 ms
    sensors, wired: what every controller of the robot shares (the QP baselines' too).

    ``path``: a path of your own instead of the scenario's (see :func:`AddTrackingControl`).
    Offline the sensors are exact (``scenario.perturbation`` describes the real robot).
    Left open: the path source's ``lambda_dot`` input and ``loop.qdot_d_input()``, for the
    controller in between. The path source ends the simulation at the tick lambda reaches its end.
    """
    T = scenario.simulation.algorithm_period
    driven = AddRobot(
        builder, scenario, offline=offline, plant=plant, robot=robot, scene_graph=scene_graph, prefix=prefix
    )
    plant, robot = driven.plant, driven.robot
    path_source = AddPathSource(builder, scenario.path, period=T, path=path, name=f"{prefix}path_source")
    sensors = AddSensorHold(
        builder,
        scenario.joint_controller,
        num_positions=plant.num_positions(robot),
        num_velocities=plant.num_velocities(robot),
        period=T,
        perturbation=PerturbationConfig() if offline else scenario.perturbation,
        name=f"{prefix}sensor_hold",
    )
    loop = RobotLoop(**vars(driven), path_source=path_source, sensor_hold=sensors)
    builder.Connect(loop.state_port(), sensors.GetInputPort("state"))
    return loop
