"""Several schemes in one diagram (``AddTrackingControl(..., prefix=)``): each runs as it runs alone,
on plants of their own or on two robots of one plant, and each logs to a file of its own."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.diagram import BLOCKS, AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.log.foxglove_layout import LayoutOf
from sm_drake.log.mcap_reader import ReadSignalLog
from sm_drake.log.tracking_log import AddTrackingLog
from sm_drake.robot.models import AddModel, ConfigureParser, resolve
from sm_drake.run.simulate import RunToLambdaEnd
from sm_drake.scenario import ParseScenario
from sm_drake.studies.figure_log import ReadLog

DURATION = 0.25  # s: 501 ticks, past the first 5 ms samples and the first SAA, PCA and RRS switchings
SHORT = [f"simulation.duration_max={DURATION}"]
DEMULTIPLEXED = (
    "path_source",
    "path_conditioning",
    "kinematic_controller",
    "redundancy_resolution",
    "sensor_hold",
)
TODAYS_NAMES = {  # the names a one-scheme diagram has always had
    "plant",
    "scene_graph",
    *(name for name in BLOCKS if name != "kinematic_robot"),
    *(f"{name}_signals" for name in DEMULTIPLEXED),
}


def _qdot_d(builder, handles):
    """A sink of the scheme's qdot_d (rad/s), every tick."""
    T = handles.scenario.simulation.algorithm_period
    return LogVectorOutput(handles.redundancy_resolution.GetOutputPort("qdot_d"), builder, publish_period=T)


def _run(builder, handles, sinks):
    """The README's way: a plain Simulator given the scheme's integration; the sinks' (ticks, size) rows."""
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    simulator.AdvanceTo(DURATION)
    return [sink.FindLog(simulator.get_context()).data().T for sink in sinks]


def _alone(scenario, **options):
    """qdot_d of ``scenario``'s scheme alone in a diagram, as the README builds it."""
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, **options)
    (qdot_d,) = _run(builder, handles, [_qdot_d(builder, handles)])
    return qdot_d


def test_the_default_prefix_keeps_todays_names():
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, LoadScenario())
    assert handles.prefix == ""
    assert {system.get_name() for system in builder.GetSystems()} == TODAYS_NAMES


def test_offline_schemes_take_a_prefix_too():
    """Section 6's integrator robot, in place of the plant and the joint controller, is prefixed too."""
    builder = DiagramBuilder()
    for prefix in ("left/", "right/"):
        AddTrackingControl(builder, LoadScenario(), offline=True, prefix=prefix)
    offline = {name for name in TODAYS_NAMES if name not in ("plant", "scene_graph", "joint_controller")}
    expected = {f"{side}/{name}" for side in ("left", "right") for name in (*offline, "kinematic_robot")}
    assert {system.get_name() for system in builder.GetSystems()} == expected
    builder.Build()


@pytest.mark.slow
@pytest.mark.parametrize(
    "right",
    [
        ["path.radius=0.2", "path.centre=[0.78, -0.15, 0.05]"],  # the PUMA again, another flower
        "arm4r_flower",  # another robot
    ],
    ids=["another flower", "another robot"],
)
def test_two_schemes_with_plants_of_their_own_run_each_as_it_runs_alone(right):
    left_scenario = LoadScenario(overrides=SHORT)
    if isinstance(right, str):
        right_scenario = LoadScenario(right, overrides=SHORT)
    else:
        right_scenario = LoadScenario(overrides=[*SHORT, *right])
    builder = DiagramBuilder()
    left = AddTrackingControl(builder, left_scenario, prefix="left/")
    right = AddTrackingControl(builder, right_scenario, prefix="right/")
    assert (left.prefix, right.prefix) == ("left/", "right/")
    names = {system.get_name() for system in builder.GetSystems()}
    assert names == {f"{side}/{name}" for side in ("left", "right") for name in TODAYS_NAMES}
    assert left.plant.get_name() == "left/plant" and right.scene_graph.get_name() == "right/scene_graph"
    left_qdot_d, right_qdot_d = _run(builder, left, [_qdot_d(builder, left), _qdot_d(builder, right)])

    assert len(left_qdot_d) == len(right_qdot_d) == round(DURATION / 0.0005) + 1
    np.testing.assert_array_equal(left_qdot_d, _alone(left_scenario))
    np.testing.assert_array_equal(right_qdot_d, _alone(right_scenario))
    # Each scheme drove its own robot: were their wires crossed, the two runs would be one.
    assert abs(left_qdot_d[-1, :4] - right_qdot_d[-1, :4]).max() > 0.01


def _add_panda(plant, name: str, X_WB: RigidTransform):
    """The packaged Panda as the model instance ``<name>::panda``, its file's weld to the world
    (``base_weld``) replaced by one at ``X_WB``."""
    parser = ConfigureParser(Parser(plant, model_name_prefix=name))
    (instance,) = parser.AddModels(str(resolve("package://sm_drake/panda/panda.urdf")))
    plant.RemoveJoint(plant.GetJointByName("base_weld", instance))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", instance), X_WB)
    return instance


# The right Panda stands 1 m along y, and its wall, canvas and side walls with it.
RIGHT = [
    "robot.base_pose.translation=[0.0, 1.0, 0.0]",
    "path.radius=0.1",
    "path.centre=[0.65, 1.05, 0.5]",
    "path_conditioning.constraints.0.y_a=1.12",
    "path_conditioning.constraints.0.y_b=0.88",
    "redundancy_resolution.constraints.0.y_e=1.07",
    "redundancy_resolution.constraints.0.y_f=0.93",
]


@pytest.mark.slow
def test_two_robots_of_one_plant_driven_by_two_schemes_run_each_as_it_runs_alone():
    """Two Pandas in one MultibodyPlant, 1 m apart (contact is not simulated), each painting its own
    flower; the controllers' models stand each where your plant welds it."""
    left_scenario = LoadScenario("panda_wall_painting", overrides=SHORT)
    right_scenario = LoadScenario("panda_wall_painting", overrides=[*SHORT, *RIGHT])
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    left_robot = _add_panda(plant, "left", RigidTransform())
    right_robot = _add_panda(plant, "right", RigidTransform([0.0, 1.0, 0.0]))
    plant.Finalize()
    assert plant.GetModelInstanceName(right_robot) == "right::panda"
    left = AddTrackingControl(builder, left_scenario, plant=plant, robot=left_robot, prefix="left/")
    right = AddTrackingControl(builder, right_scenario, plant=plant, robot=right_robot, prefix="right/")
    # Your plant keeps its name; both schemes find its scene graph (AddMultibodyPlantSceneGraph named it).
    assert left.plant is right.plant is plant and left.scene_graph is right.scene_graph is scene_graph
    assert not builder.HasSubsystemNamed("left/plant")
    left_qdot_d, right_qdot_d = _run(builder, left, [_qdot_d(builder, left), _qdot_d(builder, right)])

    np.testing.assert_array_equal(left_qdot_d, _alone(left_scenario))
    np.testing.assert_array_equal(right_qdot_d, _alone(right_scenario))  # alone: its own plant, moved
    assert abs(left_qdot_d[-1] - right_qdot_d[-1]).max() > 0.01


def test_a_scheme_on_your_plant_finds_the_scene_graph_named_under_its_prefix():
    builder = DiagramBuilder()
    scenario = LoadScenario()
    found = {}
    for side in ("left/", "right/"):
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        plant.set_name(f"{side}plant")
        scene_graph.set_name(f"{side}scene_graph")
        robot = AddModel(plant, scenario.robot.model)
        plant.Finalize()
        found[side] = (
            AddTrackingControl(builder, scenario, plant=plant, robot=robot, prefix=side),
            scene_graph,
        )
    for handles, scene_graph in found.values():
        assert handles.scene_graph is scene_graph
    builder.Build()  # every name its own


@pytest.mark.parametrize("prefix", ["left", "/left/", "left//", "a b/", "cell::arm/", "left/\n", 3])
def test_a_bad_prefix_is_refused_in_one_line_before_anything_is_added(prefix):
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match=r"prefix .*: expected") as error:
        AddTrackingControl(builder, LoadScenario(), prefix=prefix)
    assert "\n" not in str(error.value)
    assert builder.GetSystems() == []
    if prefix == "left":
        assert "did you mean 'left/'" in str(error.value)


@pytest.mark.slow
def test_each_scheme_logs_to_a_file_of_its_own_that_the_readers_read(tmp_path):
    scenarios = {
        "left/": LoadScenario(overrides=SHORT),
        "right/": LoadScenario("arm4r_flower", overrides=SHORT),
    }
    builder = DiagramBuilder()
    handles = {prefix: AddTrackingControl(builder, s, prefix=prefix) for prefix, s in scenarios.items()}
    logs = {prefix: AddTrackingLog(builder, h) for prefix, h in handles.items()}
    assert builder.HasSubsystemNamed("right/mcap_log") and builder.HasSubsystemNamed("left/scene_log")
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles["left/"].simulator_config, simulator)
    paths = {prefix: tmp_path / f"{prefix[:-1]}.mcap" for prefix in scenarios}
    with logs["left/"].Open(paths["left/"]), logs["right/"].Open(paths["right/"]):
        simulator.AdvanceTo(DURATION)

    topics = {f"/{name}" for name in (*BLOCKS, "robot") if name != "kinematic_robot"}
    for prefix, path in paths.items():
        log = ReadSignalLog(path)
        assert set(log.channels) == topics and log.has_scene  # the usual topics, whatever the prefix
        assert log.metadata["scheme"] == {"prefix": prefix}
        assert ParseScenario(log.metadata["scenario"]["yaml"], "log").name == scenarios[prefix].name
        _, recorded = logs[prefix].Recorded()
        qdot_d = handles[prefix].redundancy_resolution.signal_layout.unpack(recorded["redundancy_resolution"])
        np.testing.assert_array_equal(log.channels["/redundancy_resolution"]["qdot_d"], qdot_d["qdot_d"])
        nq = handles[prefix].plant.num_positions(handles[prefix].robot)
        assert log.channels["/robot"]["q"].shape == (round(DURATION / 0.0005) + 1, nq)  # 6 and 4 joints
        assert LayoutOf(log)  # the Foxglove layout of any run's log
        figures = ReadLog(path)  # what sm-drake figures reads
        assert figures.scenario.name == scenarios[prefix].name and figures.robot_bodies
    # What each file holds is what its scheme did alone.
    np.testing.assert_array_equal(
        ReadSignalLog(paths["right/"]).channels["/redundancy_resolution"]["qdot_d"],
        _alone(scenarios["right/"]),
    )


@pytest.mark.slow
def test_the_run_loop_runs_a_prefixed_scheme_of_a_diagram_of_two(tmp_path):
    """RunToLambdaEnd (``simulate``'s loop) takes the scheme by its handles, never a system by name."""
    scenario = LoadScenario(overrides=SHORT)
    builder = DiagramBuilder()
    left = AddTrackingControl(builder, scenario, prefix="left/")
    AddTrackingControl(builder, LoadScenario("arm4r_flower", overrides=SHORT), prefix="right/")
    sink = _qdot_d(builder, left)
    diagram = builder.Build()
    context, _ = RunToLambdaEnd(diagram, left, scenario)
    np.testing.assert_array_equal(sink.FindLog(context).data().T, _alone(scenario))
