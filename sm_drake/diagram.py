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
:func:`sm_drake.run.simulate.simulate` runs. The robot is added by
:func:`sm_drake.robot_loop.AddRobot`, the one way to add it: online the plant
under its joint controller; with ``offline=True`` Section 6's integrator
robot, the offline execution that makes a plan.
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
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder

from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.kinematic_controller import AddKinematicController, KinematicController
from sm_drake.blocks.kinematic_robot import KinematicRobot
from sm_drake.blocks.path_conditioning import AddPathConditioning, PathConditioning
from sm_drake.blocks.path_source import PathSource
from sm_drake.blocks.redundancy_resolution import AddRedundancyResolution, RedundancyResolution
from sm_drake.blocks.sensor_hold import SensorHold
from sm_drake.blocks.speed_auto_regulation import AddSpeedAutoRegulation, SpeedAutoRegulation
from sm_drake.blocks.spray_gun import AddSprayGun, SprayGun
from sm_drake.naming import CheckPrefix
from sm_drake.paths import PathSamples
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.plant import (
    MakeKinematics,
)
from sm_drake.robot_loop import AddRobotLoop, RobotLoop
from sm_drake.scenario import (
    CheckName,
    CheckSimulationConfig,
    JointSpeedLimits,
    PlantSimulatorConfig,
    Scenario,
    ScenarioError,
    ScenarioWarning,
)
from sm_drake.wiring import SignalWiring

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
            its joint controller (see :func:`sm_drake.robot_loop.AddRobot`).
        plant, robot, scene_graph: your own finalized plant and the robot's
            model instance in it, for the scheme to drive instead of adding a
            plant of its own (see :func:`sm_drake.robot_loop.AddRobot`).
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
