"""The blocks composed into a user's own diagram: named ports, documented, and a diagram a plain Simulator
runs exactly as ``simulate`` does."""

from __future__ import annotations

import importlib
import re

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, PortDataType
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.blocks.plan_player import PlanPlayer
from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate


def _table(module_name: str) -> dict[tuple[str, str], tuple[str, str]]:
    """(direction, port) -> (size, units) from a block module's docstring table (reST, by its columns)."""
    lines = importlib.import_module(module_name).__doc__.splitlines()
    rule = next(line for line in lines if re.fullmatch(r"=+( +=+){3}", line))
    columns = [match.span() for match in re.finditer("=+", rule)]
    rows = {}
    for line in lines:
        match = re.match(r"^(in|out)\s+``(\w+)``", line)
        if match:
            size, units = (line[start:end].strip() for start, end in columns[1:3])
            rows[(match.group(1), match.group(2))] = (size, units)
    return rows


def _sizes(handles) -> dict[str, int]:
    plant, robot = handles.plant, handles.robot
    return {
        "nq": plant.num_positions(robot),
        "nv": plant.num_velocities(robot),
        "n": handles.kinematics.n,
        "k": handles.kinematics.k,
    }


def _blocks():
    online, offline = DiagramBuilder(), DiagramBuilder()
    handles = AddTrackingControl(online, LoadScenario())
    spare = AddTrackingControl(offline, LoadScenario(), offline=True)
    blocks = dict(handles.blocks())
    blocks["kinematic_robot"] = spare.kinematic_robot
    blocks["plan_player"] = PlanPlayer(np.zeros((3, 6)), np.zeros((3, 6)))
    return handles, blocks


HANDLES, BLOCKS = _blocks()


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_every_port_of_a_block_is_in_its_documented_table_with_its_size_and_unit(name):
    block = BLOCKS[name]
    table = _table(type(block).__module__)
    sizes = _sizes(HANDLES)
    if hasattr(block, "names"):
        sizes["h"] = len(block.names)
    ports = [("in", block.get_input_port(i)) for i in range(block.num_input_ports())]
    ports += [("out", block.get_output_port(i)) for i in range(block.num_output_ports())]
    for direction, port in ports:
        key = (direction, port.get_name())
        assert key in table, f"{name}: {direction} port {port.get_name()!r} is not in its module's table"
        size = table[key][0]
        if port.get_data_type() == PortDataType.kVectorValued and size:
            expression = size.replace("3k", "3*k").replace("3 nv", "3*nv")
            assert eval(expression, {}, sizes) == port.size(), f"{name}.{port.get_name()}: size {size}"
    layout = block.signal_layout
    for signal, port_name in block.signal_ports.items():
        assert block.HasOutputPort(port_name), f"{name}: no port for signal {signal!r}"
        assert block.GetOutputPort(port_name).size() == layout.sizes[signal]
        assert layout.units[signal], f"{name}.{signal} has no unit"
        assert table[("out", port_name)][1] == layout.units[signal], f"{name}.{signal}: documented unit"
    documented = {port for direction, port in table if direction == "out"}
    assert documented == {block.get_output_port(i).get_name() for i in range(block.num_output_ports())}


def test_a_signal_port_carries_the_same_values_as_its_slice_of_signals():
    """Tapping ``sigma`` directly gives what a log of ``signals`` unpacks (one context, one tick)."""
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, LoadScenario())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    for block in handles.blocks().values():
        block_context = block.GetMyContextFromRoot(context)
        unpacked = block.signal_layout.unpack(block.GetOutputPort("signals").Eval(block_context))
        for signal, port in block.signal_ports.items():
            np.testing.assert_array_equal(
                block.GetOutputPort(port).Eval(block_context), np.atleast_1d(unpacked[signal])
            )


def _plain_run(scenario, *, offline=False, set_state=False):
    """The README's way: AddTrackingControl, your own sinks, a plain Simulator."""
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, offline=offline)
    T = scenario.simulation.algorithm_period
    sinks = {
        name: LogVectorOutput(block.GetOutputPort("signals"), builder, publish_period=T)
        for name, block in handles.blocks().items()
    }
    sinks["robot"] = LogVectorOutput(handles.state_port(), builder, publish_period=T)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    if set_state:
        handles.SetInitialState(simulator.get_mutable_context())
    simulator.AdvanceTo(scenario.simulation.duration_max)
    return {name: sink.FindLog(simulator.get_context()).data().T for name, sink in sinks.items()}


@pytest.mark.parametrize(
    ("overrides", "offline", "set_state"),
    [
        ([], False, False),
        ([], True, False),
        (["robot.qdot0=[0.05, -0.05, 0.0, 0.1, 0.0, 0.0]"], False, True),  # a plant keeps no default qdot
    ],
    ids=["online", "offline", "moving at t = 0"],
)
def test_a_plain_simulator_runs_what_simulate_runs_tick_for_tick(overrides, offline, set_state):
    scenario = LoadScenario(overrides=["simulation.duration_max=1.0", *overrides])
    reference = simulate(scenario, offline=offline)
    plain = _plain_run(scenario, offline=offline, set_state=set_state)
    assert len(plain["robot"]) == len(reference.t) == 2001
    np.testing.assert_array_equal(plain["robot"], np.hstack([reference.q, reference.qdot]))
    for name, block in reference.handles.blocks().items():
        packed = np.column_stack(
            [
                np.reshape(reference.signals[name][signal], (len(reference.t), -1))
                for signal in block.signal_layout.names
            ]
        )
        np.testing.assert_array_equal(plain[name], packed, err_msg=name)


def test_the_default_context_starts_at_the_scenarios_state():
    scenario = LoadScenario("arm4r_flower")
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario)
    context = builder.Build().CreateDefaultContext()
    state = handles.state_port().Eval(handles.plant.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(state, [*scenario.robot.q0, *scenario.robot.qdot0])
    sampled = handles.sensor_hold.GetOutputPort("q").Eval(handles.sensor_hold.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(sampled, scenario.robot.q0)


def test_the_robot_receives_one_port_whatever_the_options():
    for saturate in ("false", "true"):
        builder = DiagramBuilder()
        handles = AddTrackingControl(
            builder, LoadScenario(overrides=[f"limits.saturate_commands={saturate}"])
        )
        assert handles.qdot_d_command().get_name() == "qdot_d_sat"
        assert handles.qdot_d_command().get_system() is handles.redundancy_resolution


def test_constraints_of_your_own_join_the_scenarios():
    from sm_drake.constraints import PointPlanes

    builder = DiagramBuilder()
    ceiling = PointPlanes(["ceiling"], [[0, 0, 1]], [1.2], [3], K=0.1)  # the wrist centre below z = 1.2 m
    handles = AddTrackingControl(builder, LoadScenario(), configuration_constraints=[ceiling])
    assert handles.redundancy_resolution.names[-1] == "p4ceiling"
    assert handles.redundancy_resolution.GetOutputPort("sigma").size() == 19


TABLE = """<?xml version="1.0"?>
<sdf version="1.9"><model name="table">
  <link name="top"><pose>0.9 0 -0.4 0 0 0</pose>
    <inertial><mass>20</mass></inertial>
    <visual name="top"><geometry><box><size>0.6 1.2 0.05</size></box></geometry></visual></link>
  <joint name="weld" type="fixed"><parent>world</parent><child>top</child></joint>
</model></sdf>"""


def test_the_scheme_drives_the_robot_of_your_own_plant():
    """Your plant, with the robot and a cell of your own, driven by the scheme: the same run."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    from sm_drake.robot.models import AddModel

    scenario = LoadScenario(overrides=["simulation.duration_max=1.0"])
    T = scenario.simulation.algorithm_period
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = AddModel(plant, scenario.robot.model)
    Parser(plant).AddModelsFromString(TABLE, "sdf")
    plant.Finalize()
    handles = AddTrackingControl(builder, scenario, plant=plant, robot=robot)
    assert handles.plant is plant and handles.scene_graph is scene_graph
    qdot_d = LogVectorOutput(handles.redundancy_resolution.GetOutputPort("qdot_d"), builder, publish_period=T)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    simulator.AdvanceTo(1.0)
    reference = simulate(scenario)
    np.testing.assert_array_equal(
        qdot_d.FindLog(simulator.get_context()).data().T, reference.signals["redundancy_resolution"]["qdot_d"]
    )


def test_your_plant_must_be_finalized_and_given_with_its_robot():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    from sm_drake.robot.models import AddModel
    from sm_drake.scenario import ScenarioError

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = AddModel(plant, LoadScenario().robot.model)
    with pytest.raises(ScenarioError, match="must be finalized"):
        AddTrackingControl(builder, LoadScenario(), plant=plant, robot=robot)
    with pytest.raises(ValueError, match="give both plant and robot"):
        AddTrackingControl(DiagramBuilder(), LoadScenario(), plant=plant)


def test_one_function_adds_the_robot_online_or_as_the_integrator():
    """AddRobot: the plant under its joint controller, or Section 6's integrator with a drawn model."""
    from sm_drake.robot_loop import AddRobot

    scenario = LoadScenario()
    online_builder, offline_builder = DiagramBuilder(), DiagramBuilder()
    online = AddRobot(online_builder, scenario, prefix="a/")
    offline = AddRobot(offline_builder, scenario, offline=True, prefix="b/")
    assert online.kinematic_robot is None and online.joint_controller.get_name() == "a/joint_controller"
    assert offline.joint_controller is None and offline.kinematic_robot.get_name() == "b/kinematic_robot"
    names = {system.get_name() for system in online_builder.GetSystems()}
    assert names == {"a/plant", "a/scene_graph", "a/joint_controller"}
    assert {system.get_name() for system in offline_builder.GetSystems()} == {"b/kinematic_robot"}
    for robot in (online, offline):  # both at q0, the same model
        context = robot.plant.CreateDefaultContext()
        np.testing.assert_array_equal(robot.plant.GetPositions(context, robot.robot), scenario.robot.q0)
        assert robot.control_plant.num_velocities() == robot.plant.num_velocities(robot.robot)
    assert online.qdot_d_input().get_name() == offline.qdot_d_input().get_name() == "qdot_d"
    with pytest.raises(ValueError, match="drives no plant of yours"):
        AddRobot(DiagramBuilder(), scenario, offline=True, plant=online.plant, robot=online.robot)
