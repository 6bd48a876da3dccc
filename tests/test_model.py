"""The PUMA-560 model against Corke's Robotics Toolbox and the paper."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from sm_drake.robot.models import PUMA560_URL, AddModel, LoadNamedPoses, MakePlant, ModelError

rtb = pytest.importorskip("roboticstoolbox")
SE3 = pytest.importorskip("spatialmath").SE3

PEDESTAL_M = 0.67183  # d1 of roboticstoolbox-python's Puma560; the paper has d1 = 0
TCP_M = 0.450  # wrist centre to the tracked point along joint 6's axis [P 7.3 ix]
NOZZLE_M = 0.200
FLANGE_M = 0.05625
# Link 3's smallest principal moment, raised from 0.0125 to make it physical
# (models/puma560/puma560.urdf, deviation 2); in DH frame 3 it is Izz.
LINK3_I_DH = np.diag([0.066, 0.086, 0.020])
# Maximum joint torques, Armstrong, Khatib & Burdick (ICRA 1986).
EFFORT_NM = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]


def corke_puma(fix_link3: bool = False, tool_m: float = 0.0):
    """roboticstoolbox-python's Puma560 with the world at shoulder height."""
    robot = rtb.models.DH.Puma560()
    robot.links[0].d = 0.0
    robot.tool = SE3.Tz(tool_m)
    if fix_link3:
        robot.links[2].I = LINK3_I_DH
    return robot


@pytest.fixture(scope="module")
def corke():
    return corke_puma()


@pytest.fixture(scope="module")
def corke_fixed():
    return corke_puma(fix_link3=True)


def _dh_frame(robot, q, i):
    """The toolbox's DH frame i: the product of its first i link transforms."""
    T = SE3()
    for link, angle in zip(robot.links[:i], q[:i], strict=True):
        T = T * link.A(angle)
    return T


def _world_point(plant, context, frame_name):
    frame = plant.GetFrameByName(frame_name)
    return frame.CalcPoseInWorld(context).translation()


def test_positions_match_toolbox(puma, corke, random_configurations):
    plant, _ = puma
    context = plant.CreateDefaultContext()
    for q in random_configurations:
        plant.SetPositions(context, q)
        T6 = corke.fkine(q)  # frame 6, at the wrist centre
        wrist = T6.t
        axis = T6.R[:, 2]
        np.testing.assert_allclose(_world_point(plant, context, "wrist_centre"), wrist, rtol=0, atol=1e-9)
        np.testing.assert_allclose(_world_point(plant, context, "link6"), wrist, rtol=0, atol=1e-9)
        for name, distance in (("flange", FLANGE_M), ("nozzle", NOZZLE_M), ("tcp", TCP_M)):
            expected = wrist + distance * axis
            np.testing.assert_allclose(_world_point(plant, context, name), expected, rtol=0, atol=1e-9)
        # The whole end frame, orientation included.
        X_W6 = plant.GetFrameByName("link6").CalcPoseInWorld(context)
        np.testing.assert_allclose(X_W6.rotation().matrix(), T6.R, rtol=0, atol=1e-9)


def test_characteristic_points_are_the_dh_origins(puma, corke, random_configurations):
    """link1_end..link3_end are the origins of DH frames 1..3 (docs/choices.md)."""
    plant, _ = puma
    context = plant.CreateDefaultContext()
    for q in random_configurations[:20]:
        plant.SetPositions(context, q)
        for i, name in enumerate(("link1_end", "link2_end", "link3_end", "wrist_centre"), start=1):
            origin = _dh_frame(corke, q, i).t
            np.testing.assert_allclose(_world_point(plant, context, name), origin, rtol=0, atol=1e-9)


def test_jacobians_match_toolbox(puma, random_configurations):
    plant, _ = puma
    corke = corke_puma(tool_m=TCP_M)
    context = plant.CreateDefaultContext()
    tcp = plant.GetFrameByName("tcp")
    for q in random_configurations:
        plant.SetPositions(context, q)
        J_drake = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, tcp, np.zeros(3), plant.world_frame(), plant.world_frame()
        )
        J_corke = corke.jacob0(q)
        # Drake orders the spatial velocity [w; v], the toolbox [v; w].
        J_drake = np.vstack([J_drake[3:], J_drake[:3]])
        scale = np.abs(J_corke).max()
        np.testing.assert_allclose(J_drake, J_corke, rtol=1e-6, atol=1e-6 * scale)


def test_mass_matrix_matches_toolbox(puma, corke, corke_fixed, random_configurations):
    """M(q) equals the toolbox's, rotor inertia included, but for link 3's documented fix."""
    plant, _ = puma
    context = plant.CreateDefaultContext()
    largest_change = 0.0
    for q in random_configurations:
        plant.SetPositions(context, q)
        M = plant.CalcMassMatrix(context)
        # The same model with the fix applied in the toolbox: equal to 1e-6.
        M_fixed = corke_fixed.inertia(q)
        np.testing.assert_allclose(M, M_fixed, rtol=1e-6, atol=1e-6 * np.abs(M_fixed).max())
        largest_change = max(largest_change, np.abs(M - corke.inertia(q)).max())
    # The fix raises one moment by 0.0075 kg m^2; no entry of M moves by more.
    assert 1e-3 < largest_change <= 0.0075 + 1e-12


def test_gravity_matches_toolbox(puma, corke, random_configurations):
    plant, _ = puma
    context = plant.CreateDefaultContext()
    for q in random_configurations:
        plant.SetPositions(context, q)
        # Drake returns the generalized gravity force; gravload the torque holding it.
        tau_g = -plant.CalcGravityGeneralizedForces(context)
        expected = corke.gravload(q)
        np.testing.assert_allclose(tau_g, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())


def test_actuators_and_joints_match_sources(puma, corke):
    plant, instance = puma
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
    assert [a.joint().name() for a in actuators] == [f"joint{i}" for i in range(1, 7)]
    for actuator, link, effort in zip(actuators, corke.links, EFFORT_NM, strict=True):
        joint = actuator.joint()
        assert actuator.default_gear_ratio() == pytest.approx(abs(link.G), rel=1e-12)
        assert actuator.default_rotor_inertia() == pytest.approx(link.Jm, rel=1e-12)
        assert joint.default_damping() == pytest.approx(link.G**2 * link.B, rel=1e-9)
        assert actuator.effort_limit() == effort


def test_joint_limits_are_the_papers(puma):
    """q_mid +/- dq_max/2, Section 7.3 (xii); joint 6 +/-266 deg from the toolbox."""
    plant, _ = puma
    q_mid = np.array([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0])
    dq_max = np.array([5.55, 4.643, 4.521, 4.887, 3.491])
    np.testing.assert_allclose(plant.GetPositionLowerLimits()[:5], q_mid - dq_max / 2, atol=1e-9)
    np.testing.assert_allclose(plant.GetPositionUpperLimits()[:5], q_mid + dq_max / 2, atol=1e-9)
    np.testing.assert_allclose(plant.GetPositionUpperLimits()[5], np.deg2rad(266), atol=1e-9)


def test_tcp_at_paper_initial_configuration(kinematics, poses):
    """p(q(0)) = p_ref(0) - e_p(0), Section 7.3 (xiii) and eq. (40); tool axis along +x."""
    kinematics.set_positions(poses["q0"])
    p_ref_0 = np.array([0.7818, -0.1501 + 0.255 * np.sin(0), 0.0266])
    e_p_0 = np.array([0.05, 0.1, -0.05])
    np.testing.assert_allclose(p_ref_0 - e_p_0, [0.7318, -0.2501, 0.0766])
    np.testing.assert_allclose(kinematics.tcp_position(), p_ref_0 - e_p_0, rtol=0, atol=1e-3)
    axis = kinematics.tool_axis()
    assert np.arccos(np.clip(axis @ [1.0, 0.0, 0.0], -1, 1)) < 1e-3
    assert kinematics.beta() < 1e-3


def test_named_poses(puma, poses, corke):
    plant, _ = puma
    assert set(poses) == {"qz", "qr", "qs", "qn", "q0"}
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for name, q in poses.items():
        assert np.all(lower <= q) and np.all(q <= upper), f"{name} is outside the joint limits"
    for name in ("qz", "qr", "qs", "qn"):
        np.testing.assert_allclose(poses[name], getattr(corke, name), atol=1e-12)
    np.testing.assert_allclose(poses["q0"][:5], [-0.316, 1.368, -3.821, -0.401, 0.923])
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    # q3(0) = -3.821 is only 0.010 rad inside its lower limit (PAPER_NOTES).
    assert np.all(lower <= poses["q0"]) and np.all(poses["q0"] <= upper)
    assert poses["q0"][2] - lower[2] == pytest.approx(0.0103, abs=1e-4)


def test_every_link_and_the_gun_have_visual_geometry():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    instance = AddModel(plant, PUMA560_URL)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    names = {}
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        frame_id = plant.GetBodyFrameIdIfExists(index)
        geometries = inspector.GetGeometries(frame_id) if frame_id is not None else []
        names[body.name()] = {inspector.GetName(g).split("::")[-1] for g in geometries}
    for link in ("base", "link1", "link2", "link3", "link4", "link5", "link6"):
        assert names[link], f"{link} has no visual geometry"
    assert {"spray_gun_body", "spray_gun_nozzle"} <= names["link6"]


@pytest.mark.parametrize(
    ("contents", "match"),
    [
        ("<robot name='broken'><link name='a'></robot>", "cannot load robot model .*broken.urdf"),
        ("<robot name='empty'/>", "broken.urdf has no movable joints"),
        ("not xml at all", "cannot load robot model .*broken.urdf"),
    ],
)
def test_malformed_model_is_one_clear_error(tmp_path, contents, match):
    path = tmp_path / "broken.urdf"
    path.write_text(contents)
    with pytest.raises(ModelError, match=match) as error:
        MakePlant(path)
    assert "\n" not in str(error.value)


def test_missing_model_file_names_the_file(tmp_path):
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelError, match=r"model file not found: .*nowhere\.urdf$"):
        MakePlant(missing)
    with pytest.raises(ModelError, match="unknown package"):
        MakePlant("package://other/robot.urdf")
    with pytest.raises(ModelError, match=r"model file not found: package://sm_drake/nope\.urdf"):
        MakePlant("package://sm_drake/nope.urdf")


def test_bad_poses_file(tmp_path):
    path = tmp_path / "poses.yaml"
    path.write_text("qa: [0, 1]\nqb: [0, 1, 2]\n")
    with pytest.raises(ModelError, match="different lengths"):
        LoadNamedPoses(path)
    path.write_text("qa: [0, nope]\n")
    with pytest.raises(ModelError, match="'qa' is not a list of numbers"):
        LoadNamedPoses(path)
    path.write_text("qa: [0, 1\n")
    with pytest.raises(ModelError, match="not valid YAML"):
        LoadNamedPoses(path)
