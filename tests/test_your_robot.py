"""Your own robot: anywhere in the world, from a package of your own, checked at load, and no PUMA
value for a field you did not write."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from conftest import cli
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.robot.models import ConfigureParser, MakePlant, RobotBasePose, models_dir
from sm_drake.robot.plant import MakeKinematics, MakeRobotModel
from sm_drake.run.simulate import simulate
from sm_drake.scenario import DumpScenario, ParseScenario, RobotConfig, ScenarioError, ScenarioNote

# A base pose: the PUMA 0.4 m forward, 0.3 m to the right, on a 0.25 m pedestal.
SHIFT = [0.4, -0.3, 0.25]


def _Shifted(shift) -> list[str]:
    """Overrides that move the paper's task (path, canvas, walls) by ``shift`` with the robot."""
    dx, dy, dz = shift
    c = "path_conditioning.constraints.0"
    w = "redundancy_resolution.constraints.0"
    centre = [0.7818 + dx, -0.1501 + dy, 0.0266 + dz]
    return [
        f"robot.base_pose.translation={list(shift)}",
        f"path.centre={centre}",
        f"{c}.y_a={0.07 + dy}",
        f"{c}.y_b={-0.37 + dy}",
        f"{c}.z_c={0.177 + dz}",
        f"{c}.z_d={-0.123 + dz}",
        f"{w}.y_e={0.01 + dy}",
        f"{w}.y_f={-0.26 + dy}",
    ]


def test_base_pose_moves_the_tracked_point_the_characteristic_points_and_the_jacobian(random_configurations):
    config = RobotConfig()
    config.base_pose.translation = SHIFT
    config.base_pose.rpy = [0.1, -0.2, 0.7]
    X = RigidTransform(RollPitchYaw(config.base_pose.rpy), SHIFT)
    here = MakeKinematics(RobotConfig(), *MakeRobotModel(RobotConfig()))
    there = MakeKinematics(config, *MakeRobotModel(config))
    R = X.rotation().matrix()
    for q in random_configurations[:10]:
        here.set_positions(q)
        there.set_positions(q)
        np.testing.assert_allclose(there.tcp_position(), X @ here.tcp_position(), atol=1e-12)
        np.testing.assert_allclose(there.point_positions(), (X @ here.point_positions().T).T, atol=1e-12)
        np.testing.assert_allclose(there.tcp_jacobian(), R @ here.tcp_jacobian(), atol=1e-12)


def test_the_default_base_pose_leaves_the_model_and_the_dump_as_they_were():
    plant, robot = MakeRobotModel(RobotConfig())
    assert RobotBasePose(plant, robot).IsExactlyIdentity()
    assert "base_weld" in [plant.get_joint(i).name() for i in plant.GetJointIndices(robot)]
    dump = DumpScenario(LoadScenario())
    assert "base_pose" not in dump and "packages" not in dump  # a log's metadata, a plan's digest: unchanged
    moved = LoadScenario(overrides=["robot.base_pose.rpy=[0, 0, 0.5]"])
    assert ParseScenario(DumpScenario(moved)) == moved


@pytest.mark.slow
@pytest.mark.parametrize("offline", [False, True], ids=["online", "offline"])
def test_a_robot_moved_with_its_task_runs_the_same_run(offline):
    """The PUMA on a pedestal, the path and the constraints moved with it: the origin's run, to rounding
    (online: the plant and the controller's model; offline: Section 6's integrator robot)."""
    duration = ["simulation.duration_max=0.5"]
    here = simulate(LoadScenario(overrides=duration), offline=offline)
    there = simulate(LoadScenario(overrides=[*duration, *_Shifted(SHIFT)]), offline=offline)
    assert there.signals["redundancy_resolution"]["qdot_d"].shape[0] == 1001
    for block, signal in (("kinematic_controller", "e_p"), ("redundancy_resolution", "qdot_d")):
        np.testing.assert_allclose(there.signals[block][signal], here.signals[block][signal], atol=1e-9)


PEDESTAL = """<?xml version="1.0"?>
<sdf version="1.9"><model name="pedestal">
  <link name="column"><pose>0.4 -0.3 -0.2 0 0 0</pose>
    <inertial><mass>50</mass></inertial>
    <visual name="column"><geometry><box><size>0.3 0.3 0.9</size></box></geometry></visual></link>
  <joint name="weld" type="fixed"><parent>world</parent><child>column</child></joint>
</model></sdf>"""


def _PumaOnAPedestal(builder, X_WB: RigidTransform):
    """Your plant: a pedestal and the PUMA parsed by Drake's own parser, its file's weld replaced by yours."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = ConfigureParser(Parser(plant))
    (robot,) = parser.AddModels(str(models_dir() / "puma560" / "puma560.urdf"))
    parser.AddModelsFromString(PEDESTAL, "sdf")
    plant.RemoveJoint(plant.GetJointByName("base_weld", robot))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", robot), X_WB)
    plant.Finalize()
    return plant, robot


def test_the_puma_on_a_pedestal_of_your_plant_is_the_scenario_with_that_base_pose():
    overrides = ["simulation.duration_max=0.5", *_Shifted(SHIFT)]
    stated = LoadScenario(overrides=overrides)
    yours = LoadScenario(overrides=[*overrides, "robot.base_pose.translation=[0, 0, 0]"])  # from your plant
    T = stated.simulation.algorithm_period
    builder = DiagramBuilder()
    plant, robot = _PumaOnAPedestal(builder, RigidTransform(SHIFT))
    handles = AddTrackingControl(builder, yours, plant=plant, robot=robot)
    assert RobotBasePose(handles.control_plant, handles.loop.control_robot).IsNearlyEqualTo(
        RigidTransform(SHIFT), 0.0
    )
    qdot_d = LogVectorOutput(handles.redundancy_resolution.GetOutputPort("qdot_d"), builder, publish_period=T)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    simulator.AdvanceTo(0.5)
    reference = simulate(stated)
    np.testing.assert_array_equal(
        qdot_d.FindLog(simulator.get_context()).data().T, reference.signals["redundancy_resolution"]["qdot_d"]
    )


def test_your_plant_and_the_scenario_must_agree_in_one_line():
    builder = DiagramBuilder()
    plant, robot = _PumaOnAPedestal(builder, RigidTransform(SHIFT))
    elsewhere = LoadScenario(overrides=["robot.base_pose.translation=[1, 0, 0]"])
    with pytest.raises(ScenarioError, match=r"^robot\.base_pose = .* puts the base at .* your plant at "):
        AddTrackingControl(builder, elsewhere, plant=plant, robot=robot)
    other = LoadScenario("arm4r_flower")
    with pytest.raises(
        ScenarioError, match=r"^robot\.model package://sm_drake/arm4r/arm4r\.urdf holds joints \[yaw, "
    ):
        AddTrackingControl(DiagramBuilder(), other, plant=plant, robot=robot)


# A robot of your own, ROS style: a package with its package.xml, a mesh by package:// URL, a free base
# (no link "world": the URDF does not weld itself), velocity limits in its <limit> elements.
MESH = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def _WriteMyArm(root, *, drop=None):
    """``root``/my_arm: package.xml, meshes/base.obj, urdf/my_arm.urdf (arm4r's links; ``drop``: a regex
    of what to leave out of the URDF). Returns the URDF's path."""
    package = root / "my_arm"
    (package / "meshes").mkdir(parents=True)
    (package / "urdf").mkdir()
    (package / "package.xml").write_text(
        '<?xml version="1.0"?>\n<package format="2"><name>my_arm</name><version>0.1.0</version>'
        "<description>a test arm</description><maintainer email='a@b.c'>a</maintainer>"
        "<license>BSD</license></package>\n"
    )
    (package / "meshes" / "base.obj").write_text(MESH)
    urdf = (models_dir() / "arm4r" / "arm4r.urdf").read_text()
    urdf = urdf.replace('<robot name="arm4r"', '<robot name="my_arm"')
    urdf = urdf.replace('  <link name="world"/>\n', "")
    urdf = re.sub(r'  <joint name="base_weld".*?</joint>\n', "", urdf)
    urdf = urdf.replace(
        '<geometry><cylinder radius="0.05" length="0.3"/></geometry>',
        '<geometry><mesh filename="package://my_arm/meshes/base.obj"/></geometry>',
    )
    urdf = re.sub(r'effort="(\d+)"', r'effort="\1" velocity="2.0"', urdf)
    if drop:
        urdf, count = re.subn(drop, "", urdf, flags=re.DOTALL)
        assert count == 1
    path = package / "urdf" / "my_arm.urdf"
    path.write_text(urdf)
    return path


# A scenario for my_arm that writes only what no model states, and its task (arm4r_flower's).
MINIMAL = """\
name: my_arm_flower
robot:
  model: {model}
  tcp_frame: {tcp}
  task_joints: [yaw, shoulder, elbow, wrist]
  tool_axis: [1.0, 0.0, 0.0]
  q0: [-0.0565, -0.5471, 1.9746, -1.0957]
{more}path:
  centre: [0.55, 0.0, 0.10]
  radius: 0.08
path_conditioning:
  amplitude: 0.1
  constraints:
    - !Canvas {{y_a: 0.06, y_b: -0.06, z_c: 0.16, z_d: 0.04, K: 0.03}}
simulation:
  duration_max: {duration}
"""


def _WriteScenario(folder, model, *, tcp="tcp", more="", duration=0.5):
    folder.mkdir(exist_ok=True)
    path = folder / "my_cell.yaml"
    path.write_text(MINIMAL.format(model=model, tcp=tcp, more=more, duration=duration))
    return path


def test_a_package_of_your_own_a_relative_model_and_no_puma_value(tmp_path, monkeypatch):
    urdf = _WriteMyArm(tmp_path)
    scenario_file = _WriteScenario(tmp_path / "cells", "../my_arm/urdf/my_arm.urdf")
    monkeypatch.chdir(tmp_path / "my_arm")  # not the scenario's folder: the path is the file's
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = LoadScenario(str(scenario_file))
    assert scenario.robot.model == str(urdf)
    notes = [str(w.message) for w in caught if issubclass(w.category, ScenarioNote)]
    assert (
        f"limits.qdot_max not written: [2, 2, 2, 2] rad/s, the velocity limits of {scenario.robot.model}"
        in notes
    )
    assert scenario.limits.qdot_max == [2.0, 2.0, 2.0, 2.0]  # the URDF's, not the PUMA's 6 x 1 rad/s
    (joint_range,) = scenario.redundancy_resolution.constraints  # no Walls on p1..p6, no PUMA cone
    assert joint_range.q_mid == [0.0, 0.0, 0.0, 0.0] and joint_range.dq_max == [4.5, 2.7, 4.5, 4.5]
    assert any(n.startswith("redundancy_resolution.constraints not written: a JointRange") for n in notes)
    assert scenario.robot.qdot0 == [0.0] * 4 and scenario.robot.characteristic_frames == []
    assert scenario.spray_gun.nozzle_frame == "nozzle"  # the model has one
    result = simulate(scenario)  # the free base welded at the origin; its mesh found through package.xml
    assert result.signals["redundancy_resolution"]["qdot_d"].shape == (1001, 4)
    assert np.abs(result.signals["redundancy_resolution"]["qdot_d"]).max() < 10
    # The same by package:// URL, the package's folder relative to the scenario file.
    by_url = _WriteScenario(
        tmp_path / "by_url", "package://my_arm/urdf/my_arm.urdf", more="  packages: {my_arm: ../my_arm}\n"
    )
    with pytest.warns(ScenarioNote):
        scenario = LoadScenario(str(by_url))
    assert scenario.robot.packages == {"my_arm": str(tmp_path / "my_arm")}
    plant, robot = MakeRobotModel(scenario.robot)
    assert plant.num_positions(robot) == 4 and urdf.is_file()


def test_a_free_base_stands_at_its_base_pose(tmp_path):
    urdf = _WriteMyArm(tmp_path)
    here = MakePlant(urdf)
    there = MakePlant(urdf, base_pose=RigidTransform(RollPitchYaw(0, 0, 0.5), SHIFT))
    assert here[0].num_positions() == 4  # welded, not floating
    assert RobotBasePose(*there).IsNearlyEqualTo(RigidTransform(RollPitchYaw(0, 0, 0.5), SHIFT), 1e-15)


def test_a_new_robot_must_write_what_no_model_states(tmp_path):
    urdf = _WriteMyArm(tmp_path)
    bare = tmp_path / "bare.yaml"
    bare.write_text(f"robot:\n  model: {urdf}\n")
    with pytest.raises(ScenarioError) as error:
        LoadScenario(str(bare))
    assert str(error.value) == (
        f"{bare}: robot.model {urdf} is not the PUMA-560, so its values are no default: write "
        "robot.tcp_frame, robot.task_joints, robot.q0"
    )
    walls = "redundancy_resolution:\n  constraints:\n    - !Walls {y_e: 0.1, y_f: -0.1}\n"
    with pytest.raises(ScenarioError, match=r"write redundancy_resolution\.constraints\[0\]\.points, "):
        LoadScenario(str(_WriteScenario(tmp_path / "walls", urdf, more=walls)))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("drop", "tcp", "message"),
    [
        (
            r'<inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>.*?</inertial>',
            "tcp",
            "the mass matrix is singular, joint 'wrist' moves no inertia (links without mass: link4)",
        ),
        (r'<transmission name="elbow_transmission">.*?</transmission>', "tcp", "(no actuator: elbow)"),
        (None, "tool_tip", "robot.tcp_frame: {model} has no frame 'tool_tip'; its frames: "),
    ],
    ids=["no inertia", "no actuator", "no frame"],
)
def test_a_model_that_cannot_run_is_exit_2_in_one_line_at_load(tmp_path, drop, tcp, message):
    urdf = _WriteMyArm(tmp_path, drop=drop)
    scenario = _WriteScenario(tmp_path / "cell", urdf, tcp=tcp)
    log = tmp_path / "never.mcap"
    result = cli("run", "--scenario", str(scenario), "--out", str(log))
    assert result.returncode == 2, result.stderr
    last = result.stderr.splitlines()[-1]
    assert last.startswith("sm-drake: error: robot.") and message.format(model=urdf) in last, result.stderr
    assert "Traceback" not in result.stderr and not log.exists()
    assert all(line.startswith("sm-drake: note: ") for line in result.stderr.splitlines()[:-1])


def test_a_fault_without_a_log_does_not_speak_of_one(monkeypatch, capsys):
    from cases import BreakPathSource

    from sm_drake.cli import main

    BreakPathSource(monkeypatch, after=0.05)
    assert main(["run", "--no-log", "--set", "simulation.duration_max=1.0"]) == 3
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("sm-drake: stopped: non-finite value found at t = ") and "log" not in last


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "robot.packages=5",
            "override robot.packages=5: expected a map of name to value (robot.packages: name",
        ),
        ("robot.packages=[a]", "override robot.packages=[a]: expected a map of name to value"),
        ("robot.packages={sm_drake: /tmp}", "robot.packages.sm_drake = '/tmp': expected a name of your own"),
        ("robot.packages={a/b: /tmp}", "robot.packages = 'a/b': expected package names of letters"),
        (
            "robot.base_pose.rpy=[0, 1]",
            "robot.base_pose.rpy = [0.0, 1.0]: expected a list of 3 finite numbers (rad)",
        ),
        (
            "robot.base_pose.translation=[nan, 0, 0]",
            "robot.base_pose.translation = [nan, 0.0, 0.0]: expected",
        ),
    ],
)
def test_a_bad_base_pose_or_package_is_one_line_naming_it(override, message):
    from sm_drake.diagram import ValidateScenario

    with pytest.raises(ScenarioError) as error:
        ValidateScenario(LoadScenario(overrides=[override]))
    assert str(error.value).startswith(message) and "\n" not in str(error.value)


def test_a_package_folder_that_is_not_one_is_named():
    from sm_drake.robot.models import ModelError

    config = LoadScenario(overrides=["robot.packages={mine: /nonexistent/mine}"]).robot
    with pytest.raises(ModelError, match=r"^robot\.packages\.mine = '/nonexistent/mine': expected a folder"):
        MakeRobotModel(config)


TWO_LINKS = """<?xml version="1.0"?>
<sdf version="1.9"><model name="two"><pose>0.5 0 0.2 0 0 0</pose>
  <link name="base"><inertial><mass>1</mass></inertial></link>
  <link name="arm"><pose>0 0 0.1 0 0 0</pose>
    <inertial><mass>1</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz></inertia></inertial></link>
  <joint name="j1" type="revolute"><parent>base</parent><child>arm</child>
    <axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>"""


def test_a_free_sdformat_model_stands_at_its_own_pose_moved_by_base_pose(tmp_path):
    path = tmp_path / "two.sdf"
    path.write_text(TWO_LINKS)
    assert RobotBasePose(*MakePlant(path)).IsNearlyEqualTo(RigidTransform([0.5, 0, 0.2]), 1e-15)
    moved = MakePlant(path, base_pose=RigidTransform(RollPitchYaw(0, 0, np.pi / 2), [0, 1, 0]))
    assert RobotBasePose(*moved).IsNearlyEqualTo(
        RigidTransform(RollPitchYaw(0, 0, np.pi / 2), [0, 1.5, 0.2]), 1e-15
    )


def test_a_robot_whose_first_joint_moves_from_the_world_drives_from_your_plant(tmp_path):
    """No base link (joint 1's parent is world): nothing to place, so your plant's robot is the file's."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    from sm_drake.robot.models import ModelError

    urdf = (models_dir() / "arm4r" / "arm4r.urdf").read_text()
    urdf = re.sub(r'  <link name="base">.*?</link>\n', "", urdf, flags=re.DOTALL)
    urdf = re.sub(r'  <joint name="base_weld".*?</joint>\n', "", urdf)
    urdf = urdf.replace(
        '<parent link="base"/><child link="link1"/>', '<parent link="world"/><child link="link1"/>'
    )
    path = tmp_path / "no_base.urdf"
    path.write_text(urdf)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    (robot,) = ConfigureParser(Parser(plant)).AddModels(str(path))
    plant.Finalize()
    handles = AddTrackingControl(
        builder, LoadScenario("arm4r_flower", overrides=[f"robot.model={path}"]), plant=plant, robot=robot
    )
    assert handles.control_plant.num_positions() == 4
    with pytest.raises(
        ModelError, match=r"its first joint 'yaw' moves 'link1' from the world itself; to place"
    ):
        MakePlant(path, base_pose=RigidTransform([1.0, 0, 0]))
