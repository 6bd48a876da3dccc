"""The control scheme of Fig. 1 as a Drake diagram: the blocks, wired.

``AddTrackingControl(builder, scenario)`` adds the simulated robot (a
MultibodyPlant with its SceneGraph) and every block of Fig. 1 to a builder
and wires them; each block is added by its own ``Add<Block>`` function, which
checks its section of the scenario. It returns the handles, so a user can add
sinks (every signal is an output port of its block), visualizers or more
systems before building. The diagram it leaves starts where the scenario
does: a plain ``Simulator(diagram)``, given the run's integration
(``ApplySimulatorConfig(handles.simulator_config, simulator)``) and, for a
scenario with qdot0 != 0, ``handles.SetInitialState``, runs exactly what
:func:`sm_drake.run.simulate.simulate` runs. ``AddRobotLoop`` is the part
every controller shares (plant, path source, sensors, joint controller); the
QP baselines of ``sm_drake.studies.baselines`` use it too. With ``offline=True``
the plant and the joint controller give way to Section 6's integrator robot
(``sm_drake.blocks.kinematic_robot``): the offline execution that makes a plan.
With ``prefix="left/"`` every system a scheme adds is named ``left/<name>``,
so several schemes share one builder (``sm_drake.naming``).

Data flow of one tick (all blocks at T = 0.5 ms unless noted)::

    plant --state--> sensor_hold (T_R = 5 ms) --q, qdot--+
                                                          |
    path_source --p_ref--> path_conditioning --p*--> kinematic_controller
        ^                                                 | p_dot_d
        | lambda_dot (state: previous tick)               v
    speed_auto_regulation <--p_dot_d, qdot_d-- redundancy_resolution
                                                          | qdot_d_sat
    plant <--tau-- joint_controller (T_R = 5 ms) <--------+
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from sm_drake.blocks.joint_controller import AddJointController, JointController
from sm_drake.blocks.kinematic_controller import AddKinematicController, KinematicController
from sm_drake.blocks.kinematic_robot import AddKinematicRobot, KinematicRobot
from sm_drake.blocks.path_conditioning import AddPathConditioning, PathConditioning
from sm_drake.blocks.path_source import AddPathSource, PathSource
from sm_drake.blocks.redundancy_resolution import AddRedundancyResolution, RedundancyResolution
from sm_drake.blocks.sensor_hold import AddSensorHold, SensorHold
from sm_drake.blocks.speed_auto_regulation import AddSpeedAutoRegulation, SpeedAutoRegulation
from sm_drake.blocks.spray_gun import AddSprayGun, SprayGun
from sm_drake.naming import CheckPrefix
from sm_drake.paths import PathSamples
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import AddModel
from sm_drake.robot.plant import (
    AddRobot,
    CheckNamesAgainstModel,
    CheckStateAgainstModel,
    MakeKinematics,
    MakeRobotModel,
    MakeYourRobotModel,
    UseRobot,
)
from sm_drake.scenario import (
    BasePoseTransform,
    CheckName,
    CheckRobotConfig,
    CheckSimulationConfig,
    JointSpeedLimits,
    PerturbationConfig,
    PlantSimulatorConfig,
    Scenario,
    ScenarioError,
    ScenarioWarning,
)

BLOCKS = (
    "path_source",
    "speed_auto_regulation",
    "path_conditioning",
    "kinematic_controller",
    "redundancy_resolution",
    "joint_controller",
    "kinematic_robot",
    "sensor_hold",
    "spray_gun",
)


class SignalWiring:
    """Connects the blocks' signals through Drake's C++ ``Demultiplexer``, one per block.

    Every block also has a named output port per signal (a slice of its
    ``signals`` port, computed in Python); inside the scheme the same slices
    come from a demultiplexer on ``signals`` instead, which costs no Python
    call per port per tick (measured: docs/performance.md). The values, and
    when they are computed, are the same.
    """

    def __init__(self, builder: DiagramBuilder):
        self._builder = builder
        self._outputs: dict[int, dict[str, object]] = {}

    def Port(self, block, signal: str):
        """The output port carrying ``block``'s ``signal``."""
        key = id(block)
        if key not in self._outputs:
            layout = block.signal_layout
            names = [name for name in layout.names if layout.sizes[name] > 0]
            demux = self._builder.AddNamedSystem(
                f"{block.get_name()}_signals", Demultiplexer([layout.sizes[name] for name in names])
            )
            self._builder.Connect(block.GetOutputPort("signals"), demux.get_input_port(0))
            self._outputs[key] = {name: demux.get_output_port(i) for i, name in enumerate(names)}
        return self._outputs[key][signal]

    def Connect(self, block, signal: str, destination) -> None:
        self._builder.Connect(self.Port(block, signal), destination)


@dataclass
class RobotLoop:
    """What every controller of the robot shares: the robot, the path, the sensors.

    Online, the robot is the simulated plant driven by the joint controller;
    offline (Section 6), it is the integrator ``kinematic_robot`` and ``plant``
    is a model of the robot that is only drawn (it is not in the diagram).
    """

    plant: MultibodyPlant
    robot: ModelInstanceIndex
    scene_graph: object
    control_plant: MultibodyPlant
    control_robot: ModelInstanceIndex
    path_source: PathSource
    sensor_hold: SensorHold
    joint_controller: JointController | None
    kinematic_robot: KinematicRobot | None = None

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
class TrackingHandles:
    """The systems of one scheme of a tracking diagram, by role (never look them up by index)."""

    scenario: Scenario
    plant: MultibodyPlant
    robot: ModelInstanceIndex
    scene_graph: object
    control_plant: MultibodyPlant  # the controller's model of the robot
    kinematics: RobotKinematics  # a spare kinematics on the controller's model, for tools
    path_source: PathSource
    speed_auto_regulation: SpeedAutoRegulation
    path_conditioning: PathConditioning
    kinematic_controller: KinematicController
    redundancy_resolution: RedundancyResolution
    joint_controller: JointController | None  # online: the velocity loop on the plant
    kinematic_robot: KinematicRobot | None  # offline: the integrator that replaces plant and loop
    sensor_hold: SensorHold
    spray_gun: SprayGun
    loop: RobotLoop
    prefix: str = ""  # before the name of every system the scheme added ("left/": left/path_source)

    @property
    def simulator_config(self) -> SimulatorConfig:
        """The plant's integration as ``simulate`` runs it: ``ApplySimulatorConfig(handles.simulator_config,
        simulator)`` makes a plain Simulator's run ``simulate()``'s, bit for bit."""
        return PlantSimulatorConfig(self.scenario.simulation)

    @property
    def offline(self) -> bool:
        """True when the robot is the integrator of Section 6 (no dynamics)."""
        return self.kinematic_robot is not None

    def blocks(self) -> dict[str, object]:
        """Block name -> system, in the order of Fig. 1's data flow (the robot's stand-in included)."""
        blocks = {name: getattr(self, name) for name in BLOCKS}
        return {name: block for name, block in blocks.items() if block is not None}

    def constraint_names(self) -> dict[str, tuple[str, ...]]:
        """Block name -> its constraints' names, in the order of its sigma/phi/active arrays."""
        return {
            "path_conditioning": self.path_conditioning.names,
            "redundancy_resolution": self.redundancy_resolution.names,
            "speed_auto_regulation": tuple(c.name for c in self.speed_auto_regulation.constraints),
        }

    def qdot_d_command(self):
        """The port the robot receives: the RRS's ``qdot_d_sat`` (qdot_d itself unless
        ``limits.saturate_commands`` or ``saturate_qdot_d``), rad/s."""
        return self.redundancy_resolution.GetOutputPort("qdot_d_sat")

    def state_port(self):
        """The robot's true state [q; qdot] (rad, rad/s)."""
        return self.loop.state_port()

    def SetInitialState(self, root_context) -> None:
        """Puts the robot at the scenario's q0, qdot0 in ``root_context``.

        The diagram's default context already starts at q0 (and every block
        at its initial state); MultibodyPlant keeps no default velocities,
        so only a scenario with qdot0 != 0 needs this, online.
        """
        robot = self.scenario.robot
        self.loop.SetInitialState(root_context, robot.q0, robot.qdot0)


def AddDrivenRobot(
    builder: DiagramBuilder, scenario: Scenario, *, plant=None, robot=None, scene_graph=None, prefix: str = ""
):
    """The simulated robot under its 5 ms joint controller, wired both ways.

    The robot is the scenario's, on a plant of its own (:func:`AddRobot`), or
    ``robot`` of your finalized ``plant`` (:func:`UseRobot`); ``scene_graph``
    defaults to the builder's system named ``<prefix>scene_graph``, else
    ``scene_graph``. The joint controller has its own model of the robot
    (``joints.plant``), off by ``scenario.perturbation``. Left open: its
    ``qdot_d`` input. ``prefix`` goes before the names of the systems added
    (:func:`sm_drake.naming.CheckPrefix`).
    Returns (plant, robot instance, scene_graph, joint_controller).
    """
    CheckPrefix(prefix)
    if (plant is None) != (robot is None):
        raise ValueError("give both plant and robot (its model instance), or neither")
    if plant is None:
        plant, robot, scene_graph = AddRobot(builder, scenario.robot, prefix=prefix)
        control_plant, control_robot = MakeRobotModel(scenario.robot)
    else:
        control_plant, control_robot = MakeYourRobotModel(scenario.robot, plant, robot)  # first: same robot?
        UseRobot(scenario.robot, plant, robot)
        for name in dict.fromkeys((f"{prefix}scene_graph", "scene_graph")):
            if scene_graph is None and builder.HasSubsystemNamed(name):
                scene_graph = builder.GetSubsystemByName(name)
    joints = AddJointController(
        builder,
        scenario.joint_controller,
        control_plant,
        control_robot,
        perturbation=scenario.perturbation,
        name=f"{prefix}joint_controller",
    )
    builder.Connect(plant.get_state_output_port(robot), joints.GetInputPort("state"))
    builder.Connect(joints.GetOutputPort("tau"), plant.get_actuation_input_port(robot))
    return plant, robot, scene_graph, joints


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
    """Adds the robot, the path source and the 5 ms sensors, wired.

    With ``plant`` and ``robot`` (your finalized MultibodyPlant, already in
    ``builder``, and the robot's model instance in it, e.g. beside a cell of
    your own) the scheme drives that robot instead of adding a plant; the
    controller's own model of it is ``scenario.robot.model`` (with
    ``robot.packages``) with its base where your plant welds the robot's
    (:func:`sm_drake.robot.plant.MakeYourRobotModel`): it must be the file your
    robot was parsed from, and a ``robot.base_pose`` other than the identity
    must agree with your plant. ``scene_graph``: the plant's SceneGraph, for the
    scene log and Meshcat (default: the builder's system named
    ``scene_graph``, as ``AddMultibodyPlantSceneGraph`` names it). ``path``:
    a path of your own instead of the scenario's (see :func:`AddTrackingControl`).

    Online (the default), the robot is the simulated plant, continuous
    (time_step = 0), under the 5 ms joint controller; the controller uses its
    own copy of the robot model for kinematics and inverse dynamics, off by
    ``scenario.perturbation``. Offline, the robot is the integrator of
    Section 6 (:class:`KinematicRobot`), the sensors are exact and
    ``scenario.perturbation`` is ignored: it describes the real robot, which a
    plan cannot know.

    ``prefix`` goes before the name of every system added
    (:func:`sm_drake.naming.CheckPrefix`: ``"left/"`` names them
    ``left/plant``, ``left/path_source``...); the default keeps their names.

    Left open: the path source's ``lambda_dot`` input and
    ``loop.qdot_d_input()``, for the controller in between. The path source
    ends the simulation at the tick lambda reaches its end.
    """
    CheckPrefix(prefix)
    T = scenario.simulation.algorithm_period
    jc, perturbation = scenario.joint_controller, scenario.perturbation
    if offline and (plant is not None or robot is not None):
        raise ValueError("an offline run's robot is Section 6's integrator; it drives no plant of yours")
    if offline:
        CheckRobotConfig(scenario.robot)
        scene_graph = SceneGraph()  # holds the drawn model's geometry; not in the diagram
        plant = MultibodyPlant(time_step=0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        config = scenario.robot
        robot = AddModel(
            plant, config.model, packages=config.packages, base_pose=BasePoseTransform(config.base_pose)
        )
        plant.Finalize()
        CheckStateAgainstModel(config, plant, robot)
        CheckNamesAgainstModel(config, plant, robot)
        perturbation = PerturbationConfig()
        joints = None
        kinematic_robot = AddKinematicRobot(
            builder, plant, robot, config, period=jc.period, name=f"{prefix}kinematic_robot"
        )
        control_plant, control_robot = MakeRobotModel(config)
    else:
        plant, robot, scene_graph, joints = AddDrivenRobot(
            builder, scenario, plant=plant, robot=robot, scene_graph=scene_graph, prefix=prefix
        )
        kinematic_robot = None
        control_plant, control_robot = joints.plant, joints.instance
    path_source = AddPathSource(builder, scenario.path, period=T, path=path, name=f"{prefix}path_source")
    sensors = AddSensorHold(
        builder,
        jc,
        num_positions=plant.num_positions(robot),
        num_velocities=plant.num_velocities(robot),
        period=T,
        perturbation=perturbation,
        name=f"{prefix}sensor_hold",
    )
    loop = RobotLoop(
        plant, robot, scene_graph, control_plant, control_robot, path_source, sensors, joints, kinematic_robot
    )
    builder.Connect(loop.state_port(), sensors.GetInputPort("state"))
    return loop


def AddTrackingControl(
    builder: DiagramBuilder,
    scenario: Scenario,
    *,
    offline: bool = False,
    workspace_constraints: Sequence = (),
    configuration_constraints: Sequence = (),
    speed_constraints: Sequence = (),
    plant=None,
    robot=None,
    scene_graph=None,
    path=None,
    prefix: str = "",
) -> TrackingHandles:
    """Adds the robot and every block of Fig. 1 to ``builder``, wired as in Fig. 1.

    Args:
        offline: the robot is Section 6's integrator instead of the plant and
            its joint controller (see :func:`AddRobotLoop`).
        plant, robot, scene_graph: your own finalized plant and the robot's
            model instance in it, for the scheme to drive instead of adding a
            plant of its own (see :func:`AddRobotLoop`).
        path: a path of your own instead of the scenario's ``path`` section: a
            Drake ``Trajectory`` of a 3-vector (``PiecewisePolynomial``,
            ``BsplineTrajectory``; lambda is its time) or any object with the
            methods of ``sm_drake.paths.Path``; at least C2 (checked).
        workspace_constraints: constraints of your own for the PCA, after the
            scenario's (objects with the methods of ``sm_drake.constraints``).
        configuration_constraints: the same for the RRS.
        speed_constraints: velocity-constraint groups for the SAA, after W and J.
        prefix: goes before the name of every system the scheme adds, the
            plant's and scene graph's too when it adds them (``"left/"``:
            ``left/path_source``, ``left/plant``...), so that several schemes
            share one builder; ``""`` keeps the names (see
            :func:`sm_drake.naming.CheckPrefix`). The handles keep it.

    Raises:
        ScenarioError: a field of the scenario is wrong; the message names it.
        ModelError: the robot's model cannot be loaded.
        ValueError: a bad ``prefix``.
    """
    CheckPrefix(prefix)
    CheckName(scenario.name)
    CheckSimulationConfig(scenario.simulation)
    T = scenario.simulation.algorithm_period
    loop = AddRobotLoop(
        builder,
        scenario,
        offline=offline,
        plant=plant,
        robot=robot,
        scene_graph=scene_graph,
        path=path,
        prefix=prefix,
    )
    plant, robot = loop.plant, loop.robot
    nv = plant.num_velocities(robot)
    # One kinematics for the two blocks that use the sampled (q, qdot): computed once per sample.
    kinematics = MakeKinematics(scenario.robot, loop.control_plant, loop.control_robot)
    CheckPathInReach(loop.path_source.path, kinematics)
    limits = scenario.limits
    qdot_max = JointSpeedLimits(limits, nv)
    saturate = limits.saturate_commands
    source = loop.path_source
    speed = AddSpeedAutoRegulation(
        builder,
        scenario.speed_auto_regulation,
        limits,
        qdot_max=qdot_max,
        period=T,
        path_span=source.lambda_end - source.lambda_start,
        constraints=speed_constraints,
        name=f"{prefix}speed_auto_regulation",
    )
    conditioning = AddPathConditioning(
        builder,
        scenario.path_conditioning,
        p_ref_initial=source.path.evaluate(source.lambda_start)[0],
        period=T,
        constraints=workspace_constraints,
        name=f"{prefix}path_conditioning",
    )
    controller = AddKinematicController(
        builder,
        scenario.kinematic_controller,
        kinematics,
        p_dot_max=limits.p_dot_max if saturate else None,
        period=T,
        sample_period=scenario.joint_controller.period,
        name=f"{prefix}kinematic_controller",
    )
    redundancy = AddRedundancyResolution(
        builder,
        scenario.redundancy_resolution,
        kinematics,
        qdot_max=qdot_max if saturate or limits.saturate_qdot_d else None,
        period=T,
        constraints=configuration_constraints,
        name=f"{prefix}redundancy_resolution",
    )
    gun = AddSprayGun(
        builder,
        scenario.spray_gun,
        p_dot_max=limits.p_dot_max,
        period=T,
        plant=plant,
        instance=robot,
        name=f"{prefix}spray_gun",
    )
    path_source, sensors = loop.path_source, loop.sensor_hold
    wire = SignalWiring(builder)
    connect = wire.Connect
    builder.Connect(speed.GetOutputPort("lambda_dot"), path_source.GetInputPort("lambda_dot"))
    for name in ("p_ref", "p_ref_dot", "p_ref_ddot"):
        connect(path_source, name, conditioning.GetInputPort(name))
    connect(conditioning, "p_ref_star", controller.GetInputPort("p_ref_star"))
    connect(conditioning, "p_ref_star_dot", controller.GetInputPort("p_ref_star_dot"))
    connect(sensors, "q", controller.GetInputPort("q"))
    connect(sensors, "qdot", controller.GetInputPort("qdot"))
    connect(controller, "e_p", gun.GetInputPort("e_p"))
    connect(controller, "p_dot", gun.GetInputPort("p_dot"))
    # The RRS and the robot get the *_sat commands (equal to the raw ones unless
    # limits.saturate_commands or saturate_qdot_d); the SAA always sees the raw ones, so it still slows
    # lambda.
    connect(controller, "p_dot_d_sat", redundancy.GetInputPort("p_dot_d"))
    connect(sensors, "q", redundancy.GetInputPort("q"))
    connect(sensors, "qdot", redundancy.GetInputPort("qdot"))
    if scenario.speed_auto_regulation.tcp_between_samples == "extrapolated":  # the SAA's eq. (11) alone
        builder.Connect(controller.GetOutputPort("p_dot_d_extrapolated"), speed.GetInputPort("p_dot_d"))
    else:
        connect(controller, "p_dot_d", speed.GetInputPort("p_dot_d"))
    connect(redundancy, "qdot_d", speed.GetInputPort("qdot_d"))
    connect(redundancy, "qdot_d_sat", loop.qdot_d_input())

    return TrackingHandles(
        scenario=scenario,
        plant=plant,
        robot=robot,
        scene_graph=loop.scene_graph,
        control_plant=loop.control_plant,
        kinematics=MakeKinematics(scenario.robot, loop.control_plant, loop.control_robot),
        path_source=path_source,
        speed_auto_regulation=speed,
        path_conditioning=conditioning,
        kinematic_controller=controller,
        redundancy_resolution=redundancy,
        joint_controller=loop.joint_controller,
        kinematic_robot=loop.kinematic_robot,
        sensor_hold=sensors,
        spray_gun=gun,
        loop=loop,
        prefix=prefix,
    )


def CheckPathInReach(path, kinematics: RobotKinematics, where: str = "path") -> None:
    """The path's start within the robot's reach, and a warning for the first later point beyond it
    (600 samples): reach is the chain's length from the robot's first moving joint to the tracked
    point (:meth:`RobotKinematics.reach`), so a point beyond it cannot be reached at all.

    Raises:
        ScenarioError: the start out of reach, with its distance and the reach.

    Warns:
        ScenarioWarning: a later point out of reach: the tcp cannot follow it (far beyond, the run traps).
    """
    origin, reach = kinematics.reach()
    if not np.isfinite(reach):
        return
    lams, points = PathSamples(path)
    distances = np.linalg.norm(points - origin, axis=1)
    far = np.flatnonzero(distances > reach)
    if not far.size:
        return
    i = int(far[0])
    where_it_is = (
        f"the point {np.round(points[i], 4).tolist()} m at lambda = {lams[i]:.4g} is {distances[i]:.3f} m "
        f"from the robot's first joint at {np.round(origin, 4).tolist()} m"
    )
    if i == 0:
        raise ScenarioError(f"{where}: {where_it_is}; expected the start within its reach of {reach:.3f} m")
    worst = float(distances.max() - reach)
    message = (
        f"{where}: {where_it_is}, beyond its reach of {reach:.3f} m (by up to {1e3 * worst:.1f} mm): the tcp "
        "cannot follow the path there, and a run that cannot close the error stops, trapped"
    )
    warnings.warn(ScenarioWarning(message), stacklevel=3)


def ValidateScenario(scenario: Scenario) -> None:
    """Every rule a run holds ``scenario`` to: a dry build of its diagram.

    The scheme is added to a builder that is then dropped (:func:`AddTrackingControl`,
    online: the perturbation's rules too), so validation applies the very rules a
    run does, in the blocks' constructors and where the scenario's sections
    are applied, with the robot's model (milliseconds: a model is parsed once).
    Nothing is simulated or written.

    Raises:
        ScenarioError: one line naming the field, its value and what was expected.
        ModelError: the robot's model cannot be loaded.

    Warns:
        ScenarioWarning: as a run would (q0 outside the joint limits, a path beyond reach).
    """
    AddTrackingControl(DiagramBuilder(), scenario)
