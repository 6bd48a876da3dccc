"""The third robot: a Franka Emika Panda (7 joints) painting a wall, through the same blocks unchanged.

The model (models/panda/panda.urdf, written by tools/make_panda_urdf.py) is
held to the Robotics Toolbox's Panda it comes from; the scenario runs end to
end from the command line, its summary and figures included.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
from conftest import cli
from pydrake.multibody.tree import MultibodyForces
from spatialmath import SE3

from sm_drake.load import LoadScenario
from sm_drake.log.mcap_reader import ReadSignalLog
from sm_drake.robot.models import MakePlant
from sm_drake.run.simulate import simulate
from sm_drake.run.summary import summarize

PANDA_URL = "package://sm_drake/panda/panda.urdf"


@pytest.fixture(scope="module")
def panda():
    return MakePlant(PANDA_URL)


@pytest.fixture(scope="module")
def toolbox():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import roboticstoolbox as rtb

        robot = rtb.models.DH.Panda()
    robot.tool = SE3()  # the flange: the toolbox's hand is replaced by the spray gun
    return robot


@pytest.fixture(scope="module")
def configurations(panda):
    plant, _ = panda
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return np.random.default_rng(7).uniform(low, high, (20, 7))


def test_the_urdf_is_what_the_script_writes():
    sys.path.insert(0, "tools")
    try:
        from make_panda_urdf import OUT, MakeUrdf
    finally:
        sys.path.pop(0)

    def body(text):  # the toolbox's version in the header may differ from the one that wrote it
        return [line for line in text.splitlines() if "roboticstoolbox-python" not in line]

    assert body(OUT.read_text()) == body(MakeUrdf())


def test_flange_poses_match_the_toolbox(panda, toolbox, configurations):
    plant, _ = panda
    context = plant.CreateDefaultContext()
    flange = plant.GetFrameByName("flange")
    for q in configurations:
        plant.SetPositions(context, q)
        X = flange.CalcPoseInWorld(context)
        expected = toolbox.fkine(q)
        np.testing.assert_allclose(X.translation(), expected.t, atol=1e-12)
        np.testing.assert_allclose(X.rotation().matrix(), expected.R, atol=1e-12)


def test_inverse_dynamics_matches_the_toolbox(panda, toolbox, configurations):
    """M(q) qdd + C(q, qd) qd + g(q), the toolbox's recursive Newton-Euler against Drake's."""
    plant, _ = panda
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(8)
    forces = MultibodyForces(plant)
    for q in configurations:
        qd, qdd = rng.uniform(-2, 2, 7), rng.uniform(-5, 5, 7)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, qd)
        forces.SetZero()
        plant.CalcForceElementsContribution(context, forces)  # gravity
        tau = plant.CalcInverseDynamics(context, qdd, forces)
        expected = toolbox.rne(q, qd, qdd)
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_limits_are_frankas(panda):
    plant, instance = panda
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
    assert [a.effort_limit() for a in actuators] == [87.0] * 4 + [12.0] * 3
    joints = [a.joint() for a in actuators]
    assert [j.velocity_upper_limits()[0] for j in joints] == [2.175] * 4 + [2.61] * 3
    scenario = LoadScenario("panda_wall_painting")
    assert scenario.limits.qdot_max == [2.175] * 4 + [2.61] * 3


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    """The scenario from the command line, logged, then its figures from the log alone."""
    folder = tmp_path_factory.mktemp("panda")
    log = folder / "panda.mcap"
    run = cli("run", "--scenario", "panda_wall_painting", "--out", str(log), timeout=600)
    figures = cli("figures", str(log), "--out", str(folder / "figures"), timeout=600)
    return run, figures, log, folder


@pytest.mark.slow
def test_the_panda_paints_the_wall_within_every_limit(panda_run):
    run, figures, log, folder = panda_run
    assert run.returncode == 0, run.stderr  # completed, within its limits
    assert "task completed" in run.stdout
    assert figures.returncode == 0, figures.stderr
    assert len(list((folder / "figures").glob("fig*.png"))) == 8
    data = ReadSignalLog(log)
    assert data.metadata["constraints"]["redundancy_resolution"].split(",") == [
        "p1e", "p2e", "p1f", "p2f", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "or"
    ]  # fmt: skip
    assert data.channels["/robot"]["q"].shape[1] == 7


@pytest.mark.slow
def test_the_panda_run_meets_the_papers_claims():
    """The claims the case study checks, on the third robot: constraints of all three groups act and
    hold, speeds within their limits after the start, no ringing."""
    run = simulate(LoadScenario("panda_wall_painting"))
    assert run.completed
    summary = summarize(run)
    after = run.t > 1.0
    assert summary.joint_speed_time_above == 0.0 and summary.ringing <= 0.03
    pca = run.signals["path_conditioning"]
    rrs = run.signals["redundancy_resolution"]
    assert pca["active"].any(axis=0).all()  # all four canvas planes act
    acting = {
        name
        for name, on in zip(
            run.constraint_names["redundancy_resolution"], rrs["active"][after].any(axis=0), strict=True
        )
        if on
    }
    assert {"p2e", "p2f", "or"} <= acting  # a wall on each side, and the tool cone
    assert pca["sigma"].max() <= 1e-3
    assert run.configuration_sigma()[after].max() <= 1e-3
    assert np.linalg.norm(run.tcp_velocity(), axis=1)[after].max() <= run.scenario.limits.p_dot_max * 1.05
    assert summary.error_max < 5e-3
