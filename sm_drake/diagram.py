"""The control scheme of Fig. 1 as a Drake diagram.

``AddTrackingControl(builder, scenario)`` adds the simulated robot (a
MultibodyPlant with its SceneGraph) and every block of Fig. 1 to a builder
and wires them; it returns the handles, so a user can add sinks, visualizers
or more systems before building. ``MakeTrackingDiagram(scenario)`` builds the
whole thing, recording every block's ``signals`` port and the robot's state
every tick: in Drake's ``VectorLogSink``s, or, with a log, in the MCAP sinks
(signals, /tf, /scene) instead; and optionally Meshcat. ``AddRobotLoop`` is the part every
controller shares (plant, path source, sensors, joint controller); the QP
baselines of ``sm_drake.apps.baselines`` use it too. With ``offline=True`` the
plant and the joint controller give way to Section 6's integrator robot
(``sm_drake.blocks.kinematic_robot``): the offline execution that makes a plan.

Data flow of one tick (all blocks at T = 0.5 ms unless noted)::

    plant --state--> sensor_hold (T_R = 5 ms) --q, qdot--+
                                                          |
    path_source --p_ref--> path_conditioning --p*--> kinematic_controller
        ^                                                 | p_dot_d
        | lambda_dot (state: previous tick)               v
    speed_auto_regulation <--p_dot_d, qdot_d-- redundancy_resolution
                                                          | qdot_d
    plant <--tau-- joint_controller (T_R = 5 ms) <--------+
"""

from __future__ import annotations

from dataclasses import dataclass

import foxglove
import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, SceneGraph
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput, VectorLogSink

from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.blocks.kinematic_robot import KinematicRobot
from sm_drake.blocks.path_conditioning import PathConditioning
from sm_drake.blocks.path_source import FlowerPath, PathSource
from sm_drake.blocks.redundancy_resolution import RedundancyResolution
from sm_drake.blocks.sensor_hold import SensorHold
from sm_drake.blocks.speed_auto_regulation import SpeedAutoRegulation
from sm_drake.blocks.spray_gun import SprayGun
from sm_drake.constraints import (
    JointLimits,
    JointSpeed,
    PointPlanes,
    ToolCone,
    WorkspacePlanes,
    WorkspaceSpeed,
)
from sm_drake.log.foxglove_scene import (
    PLANE_SIDE_M,
    ConstraintPlaneEntities,
    PlaneTransform,
    SceneLogger,
    path_points,
)
from sm_drake.log.mcap_log import McapLogger, robot_layout
from sm_drake.robot.kinematics import FindFrame, RobotKinematics
from sm_drake.robot.models import AddModel, MakePlant, ModelError
from sm_drake.scenario import (
    Canvas,
    JointRange,
    PerturbationConfig,
    Plane,
    PointPlane,
    Scenario,
    ScenarioError,
    ToolOrientation,
    Walls,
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

    Every block also has a named output port per signal it offers (a slice
    of its ``signals`` port, computed in Python); inside our own diagrams the
    same slices come from a demultiplexer on ``signals`` instead, which
    costs no Python call per port per tick (measured: docs/performance.md).
    The values, and when they are computed, are the same.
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
class TrackingHandles:
    """The systems of one tracking diagram, by role (never look them up by index)."""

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
    loggers: dict[str, VectorLogSink] | None = None  # block name (and "robot") -> its log
    meshcat: MeshcatVisualizer | None = None
    mcap: McapLogger | None = None  # the MCAP sink, when the run is logged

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


def MakeKinematics(
    scenario: Scenario, plant: MultibodyPlant, instance: ModelInstanceIndex
) -> RobotKinematics:
    """The robot's kinematics as the scenario defines it, on ``plant``."""
    robot = scenario.robot
    canvas_normal = next(
        (
            c.canvas_normal
            for c in scenario.redundancy_resolution.constraints
            if isinstance(c, ToolOrientation)
        ),
        (1.0, 0.0, 0.0),
    )
    return RobotKinematics(
        plant,
        instance,
        tcp_frame=robot.tcp_frame,
        characteristic_frames=robot.characteristic_frames,
        task_joints=robot.task_joints,
        tool_axis=robot.tool_axis,
        canvas_normal=canvas_normal,
    )


def MakeWorkspaceConstraints(scenario: Scenario) -> list:
    """The PCA's constraint objects from the scenario."""
    out = []
    for c in scenario.path_conditioning.constraints:
        if isinstance(c, Canvas):
            out.append(WorkspacePlanes.Canvas(c.y_a, c.y_b, c.z_c, c.z_d, c.K))
        elif isinstance(c, Plane):
            out.append(WorkspacePlanes([c.name], [c.normal], [c.offset], c.K))
        else:  # pragma: no cover - the scenario's types are closed
            raise TypeError(f"unknown path-conditioning constraint {c!r}")
    return out


def MakeConfigurationConstraints(scenario: Scenario) -> list:
    """The RRS's constraint objects from the scenario."""
    out = []
    for c in scenario.redundancy_resolution.constraints:
        if isinstance(c, Walls):
            out.append(PointPlanes.Walls(c.y_e, c.y_f, [i - 1 for i in c.points], c.K))
        elif isinstance(c, PointPlane):
            out.append(PointPlanes([c.name], [c.normal], [c.offset], [i - 1 for i in c.points], c.K))
        elif isinstance(c, JointRange):
            out.append(JointLimits(c.q_mid, c.dq_max, c.K))
        elif isinstance(c, ToolOrientation):
            out.append(ToolCone(c.beta_max, c.K))
        else:  # pragma: no cover
            raise TypeError(f"unknown redundancy-resolution constraint {c!r}")
    return out


def JointSpeedLimits(scenario: Scenario, num_velocities: int) -> np.ndarray:
    """``speed_auto_regulation.qdot_max`` for every velocity of the robot, rad/s.

    Raises:
        ValueError: neither one speed nor one per velocity.
    """
    qdot_max = np.asarray(scenario.speed_auto_regulation.qdot_max, dtype=float)
    if qdot_max.ndim > 1 or qdot_max.size not in (1, num_velocities):
        raise ValueError(
            f"speed_auto_regulation.qdot_max = {scenario.speed_auto_regulation.qdot_max!r}: expected "
            f"one speed, or {num_velocities}, one per velocity of the robot"
        )
    return np.broadcast_to(qdot_max.ravel(), (num_velocities,)).copy()


def MakeSpeedConstraints(scenario: Scenario, num_velocities: int) -> list:
    """The SAA's constraint groups W and J from the scenario."""
    saa = scenario.speed_auto_regulation
    return [
        WorkspaceSpeed(saa.p_dot_max, margin=saa.p_dot_margin),
        JointSpeed(JointSpeedLimits(scenario, num_velocities), margin=saa.qdot_margin),
    ]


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


def AddRobotLoop(builder: DiagramBuilder, scenario: Scenario, *, offline: bool = False) -> RobotLoop:
    """Adds the robot, the path source and the 5 ms sensors, wired.

    Online (the default), the robot is the simulated plant, continuous
    (time_step = 0), under the 5 ms joint controller; the controller uses its
    own copy of the robot model for kinematics and inverse dynamics. Offline,
    the robot is the integrator of Section 6 (:class:`KinematicRobot`), the
    sensors are exact and ``scenario.perturbation`` is ignored: it describes
    the real robot, which a plan cannot know.

    Left open: the path source's ``lambda_dot`` input and
    ``loop.qdot_d_input()``, for the controller in between. The path source
    ends the simulation at the tick lambda reaches its end (``terminate_at_end``).
    """
    T = scenario.simulation.algorithm_period
    path, jc, perturbation = scenario.path, scenario.joint_controller, scenario.perturbation
    if offline:
        scene_graph = SceneGraph()  # holds the drawn model's geometry; not in the diagram
        plant = MultibodyPlant(time_step=0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        robot = AddModel(plant, scenario.robot.model)
        plant.Finalize()
        perturbation = PerturbationConfig()
        control_plant, control_robot = MakePlant(scenario.robot.model)
    else:
        plant, robot, scene_graph, joints = AddPlantAndJointController(builder, scenario)
        control_plant, control_robot = joints.plant, joints.instance
    nq, nv = plant.num_positions(robot), plant.num_velocities(robot)
    flower = FlowerPath(path.centre, path.radius, path.frequency, path.phase)
    path_source = builder.AddNamedSystem(
        "path_source",
        PathSource(
            flower,
            lambda_start=path.lambda_start,
            lambda_end=path.lambda_end,
            period=T,
            terminate_at_end=True,
        ),
    )
    sensors = builder.AddNamedSystem(
        "sensor_hold",
        SensorHold(
            nq,
            nv,
            sample_period=jc.period,
            period=T,
            noise_std=(perturbation.sensor_noise_q, perturbation.sensor_noise_qdot),
            latency_ticks=perturbation.latency_ticks,
            seed=perturbation.seed,
        ),
    )
    loop = RobotLoop(plant, robot, scene_graph, control_plant, control_robot, path_source, sensors, None)
    if offline:
        loop.kinematic_robot = builder.AddNamedSystem(
            "kinematic_robot", KinematicRobot(plant, robot, period=jc.period, q0=scenario.robot.q0)
        )
    else:
        loop.joint_controller = joints
    builder.Connect(loop.state_port(), sensors.GetInputPort("state"))
    return loop


def AddPlantAndJointController(builder: DiagramBuilder, scenario: Scenario):
    """Adds the simulated robot (continuous plant and SceneGraph) under its 5 ms joint controller.

    The joint controller has its own model of the robot (``joint_controller.plant``),
    off by ``scenario.perturbation``. Left open: its ``qdot_d`` input.
    Returns (plant, robot instance, scene_graph, joint_controller).
    """
    jc, perturbation = scenario.joint_controller, scenario.perturbation
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name("plant")
    robot = AddModel(plant, scenario.robot.model)
    plant.Finalize()
    actuated, nv = plant.num_actuated_dofs(robot), plant.num_velocities(robot)
    if actuated != nv:  # the joint controller drives every joint of the robot
        raise ScenarioError(
            f"robot.model {scenario.robot.model}: {actuated} actuated joints of {nv}; the joint "
            "controller drives every joint: give each one an actuator (a <transmission> in URDF)"
        )
    control_plant, control_robot = MakePlant(scenario.robot.model)
    joints = builder.AddNamedSystem(
        "joint_controller",
        JointController(
            control_plant,
            control_robot,
            K_dj=jc.K_dj * (1.0 + perturbation.gain_error),
            period=jc.period,
            mass_scales=perturbation.mass_scales,
        ),
    )
    builder.Connect(plant.get_state_output_port(robot), joints.GetInputPort("state"))
    builder.Connect(joints.GetOutputPort("tau"), plant.get_actuation_input_port(robot))
    return plant, robot, scene_graph, joints


def AddTrackingControl(
    builder: DiagramBuilder, scenario: Scenario, *, offline: bool = False
) -> TrackingHandles:
    """Adds the robot and every block of Fig. 1 to ``builder``, wired as in Fig. 1.

    ``offline``: the robot is Section 6's integrator instead of the plant and
    its joint controller (see :func:`AddRobotLoop`).
    """
    T = scenario.simulation.algorithm_period
    loop = AddRobotLoop(builder, scenario, offline=offline)
    try:  # used only to draw the spray cone, but wrong whether a run draws it or not
        FindFrame(loop.plant, loop.robot, scenario.spray_gun.nozzle_frame)
    except ModelError as error:
        raise ScenarioError(f"spray_gun.nozzle_frame: {error}") from None
    plant, robot, control_plant, control_robot = (
        loop.plant,
        loop.robot,
        loop.control_plant,
        loop.control_robot,
    )
    nv = plant.num_velocities(robot)
    # One kinematics for the two blocks that use the sampled (q, qdot): computed once per sample.
    kinematics = MakeKinematics(scenario, control_plant, control_robot)
    path = scenario.path
    saa, pca, kc, rrs = (
        scenario.speed_auto_regulation,
        scenario.path_conditioning,
        scenario.kinematic_controller,
        scenario.redundancy_resolution,
    )
    path_source, sensors = loop.path_source, loop.sensor_hold

    def add(name, system):
        system.set_name(name)
        return builder.AddSystem(system)

    speed = add(
        "speed_auto_regulation",
        SpeedAutoRegulation(
            MakeSpeedConstraints(scenario, nv),
            num_velocities=nv,
            lambda_dot_d=saa.lambda_dot_d,
            alpha=saa.alpha,
            f_initial=saa.f_initial,
            period=T,
        ),
    )
    conditioning = add(
        "path_conditioning",
        PathConditioning(
            MakeWorkspaceConstraints(scenario),
            alpha=pca.alpha,
            amplitude=pca.amplitude,
            amplitude_bound_factor=pca.amplitude_bound_factor,
            p_ref_initial=path_source.path.evaluate(path.lambda_start)[0],
            period=T,
        ),
    )
    saturate = saa.saturate_commands
    controller = add(
        "kinematic_controller",
        KinematicController(kinematics, K_p=kc.K_p, p_dot_max=saa.p_dot_max if saturate else None),
    )
    redundancy = add(
        "redundancy_resolution",
        RedundancyResolution(
            kinematics,
            MakeConfigurationConstraints(scenario),
            alpha=rrs.alpha,
            amplitude=rrs.amplitude,
            amplitude_bound_factor=rrs.amplitude_bound_factor,
            phi_velocity=rrs.phi_velocity,
            singular_threshold=rrs.singular_threshold,
            max_damping=rrs.max_damping,
            qdot_max=JointSpeedLimits(scenario, nv) if saturate else None,
            period=T,
        ),
    )
    gun = add(
        "spray_gun",
        SprayGun(
            error_threshold=scenario.spray_gun.error_threshold,
            p_dot_max=saa.p_dot_max,
            proportional_flow=scenario.spray_gun.proportional_flow,
            period=T,
        ),
    )
    wire = SignalWiring(builder)
    connect = wire.Connect
    builder.Connect(speed.GetOutputPort("lambda_dot"), path_source.GetInputPort("lambda_dot"))
    connect(sensors, "qdot", controller.GetInputPort("qdot"))
    connect(controller, "e_p", gun.GetInputPort("e_p"))
    connect(controller, "p_dot", gun.GetInputPort("p_dot"))
    for name in ("p_ref", "p_ref_dot", "p_ref_ddot"):
        connect(path_source, name, conditioning.GetInputPort(name))
    connect(conditioning, "p_ref_star", controller.GetInputPort("p_ref_star"))
    connect(conditioning, "p_ref_star_dot", controller.GetInputPort("p_ref_star_dot"))
    connect(sensors, "q", controller.GetInputPort("q"))
    # With saturation, the RRS and the joint controller get the capped commands;
    # the SAA always sees the raw ones, so it still slows lambda.
    suffix = "_sat" if saturate else ""
    connect(controller, "p_dot_d" + suffix, redundancy.GetInputPort("p_dot_d"))
    connect(sensors, "q", redundancy.GetInputPort("q"))
    connect(sensors, "qdot", redundancy.GetInputPort("qdot"))
    connect(controller, "p_dot_d", speed.GetInputPort("p_dot_d"))
    connect(redundancy, "qdot_d", speed.GetInputPort("qdot_d"))
    connect(redundancy, "qdot_d" + suffix, loop.qdot_d_input())

    return TrackingHandles(
        plant=plant,
        robot=robot,
        scene_graph=loop.scene_graph,
        control_plant=control_plant,
        kinematics=MakeKinematics(scenario, control_plant, control_robot),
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
    )


def AddSceneLogger(builder, scenario: Scenario, handles: TrackingHandles, context: foxglove.Context):
    """Adds the /tf and /scene publisher for Foxglove's 3D panel (docs/log.md)."""
    plant, robot = handles.plant, handles.robot
    nozzle, tcp = scenario.spray_gun.nozzle_frame, scenario.robot.tcp_frame
    context_plant = plant.CreateDefaultContext()
    stand_off = np.linalg.norm(
        plant.CalcRelativeTransform(
            context_plant, plant.GetFrameByName(nozzle, robot), plant.GetFrameByName(tcp, robot)
        ).translation()
    )
    source = handles.path_source
    scene = builder.AddNamedSystem(
        "scene_log",
        SceneLogger(
            context,
            plant,
            handles.scene_graph,
            robot,
            named_frames=[nozzle, tcp],
            nozzle_frame=nozzle,
            stand_off=stand_off,
            path_points=path_points(source.path, source.lambda_start, source.lambda_end),
            static_entities=ConstraintPlaneEntities(
                handles.path_conditioning.constraints,
                handles.redundancy_resolution.constraints,
                path_centre=np.asarray(scenario.path.centre, dtype=float),
                robot_origin=np.zeros(3),
            ),
        ),
    )
    builder.Connect(handles.loop.body_poses_port(), scene.GetInputPort("body_poses"))
    builder.Connect(handles.path_conditioning.GetOutputPort("p_ref_star"), scene.GetInputPort("p_ref_star"))
    builder.Connect(handles.spray_gun.GetOutputPort("on"), scene.GetInputPort("gun_on"))
    return scene


def AddMeshcat(builder, scenario: Scenario, handles: TrackingHandles, meshcat: Meshcat) -> MeshcatVisualizer:
    """Adds Drake's Meshcat visualizer of the robot, and draws the path and the constraint planes."""
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, handles.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
    )
    source = handles.path_source
    points = path_points(source.path, source.lambda_start, source.lambda_end)
    meshcat.SetLine("paths/original", points.T, 2.0, Rgba(0.55, 0.55, 0.6, 1.0))
    centre = np.asarray(scenario.path.centre, dtype=float)
    for group, constraints, near, rgba in (
        ("pca", handles.path_conditioning.constraints, centre, Rgba(0.2, 0.45, 0.95, 0.25)),
        ("rrs", handles.redundancy_resolution.constraints, np.zeros(3), Rgba(0.9, 0.2, 0.2, 0.2)),
    ):
        for i, c in enumerate(constraints):
            if not (hasattr(c, "normals") and hasattr(c, "offsets")):
                continue
            for j, (n, d) in enumerate(zip(c.normals, c.offsets, strict=True)):
                path = f"planes/{group}/{i}/{j}"
                meshcat.SetObject(path, Box(PLANE_SIDE_M, PLANE_SIDE_M, 0.002), rgba)
                meshcat.SetTransform(path, PlaneTransform(n, d, near))
    return visualizer


def MakeTrackingDiagram(
    scenario: Scenario,
    *,
    mcap_context: foxglove.Context | None = None,
    meshcat: Meshcat | None = None,
    offline: bool = False,
) -> tuple[Diagram, TrackingHandles]:
    """The whole diagram of Fig. 1, logging every block's signals every tick.

    Every block's ``signals`` port and the robot's state go to Drake's
    in-memory ``VectorLogSink``; with ``mcap_context`` (see
    :func:`sm_drake.log.mcap_log.OpenMcapLog`) they go to the MCAP log instead,
    whose sink keeps the same rows in memory. A
    periodic log at t_k sees the diagram before the discrete updates at t_k:
    exactly the values the Main Loop computes at tick k. With ``meshcat``, the
    robot is also drawn in Drake's Meshcat (online only). ``offline``: the
    robot is Section 6's integrator (:func:`AddRobotLoop`).
    """
    if offline and meshcat is not None:
        raise ValueError("Meshcat draws the simulated plant; an offline run has none")
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, offline=offline)
    T = scenario.simulation.algorithm_period
    ports = {name: block.GetOutputPort("signals") for name, block in handles.blocks().items()}
    ports["robot"] = handles.loop.state_port()
    if mcap_context is None:  # with a log, the MCAP sink keeps the rows it writes
        handles.loggers = {}
        for name, port in ports.items():
            logger = LogVectorOutput(port, builder, publish_period=T)
            logger.set_name(f"log_{name}")
            handles.loggers[name] = logger
    else:
        plant, robot = handles.plant, handles.robot
        mcap = builder.AddNamedSystem(
            "mcap_log",
            McapLogger(
                mcap_context,
                {name: block.signal_layout for name, block in handles.blocks().items()},
                robot_layout(plant.num_positions(robot), plant.num_velocities(robot)),
                period=T,
            ),
        )
        for name, port in ports.items():
            builder.Connect(port, mcap.GetInputPort(name))
        handles.mcap = mcap
        AddSceneLogger(builder, scenario, handles, mcap_context)
    if meshcat is not None:
        handles.meshcat = AddMeshcat(builder, scenario, handles, meshcat)
    diagram = builder.Build()
    diagram.set_name("tracking")
    return diagram, handles
