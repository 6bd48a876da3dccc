"""mink, the peer of the benchmarks, holds the scheme's constraints on the same models and tracks the
same reference (the peers extra; skipped where it is not installed)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mink", reason="the peers extra (pip install 'sm-drake[peers]') is not installed")

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
from sm_drake.constraints import EvaluateAll
from sm_drake.load import LoadScenario
from sm_drake.robot.plant import MakeKinematics
from sm_drake.studies.baselines import SimulateBaseline
from sm_drake.studies.mink_peer import MinkPeer

ROBOTS = ("puma560_spray_painting", "panda_wall_painting")


@pytest.mark.parametrize(
    "name, overrides",
    [
        (ROBOTS[0], []),
        (ROBOTS[1], []),
        (ROBOTS[1], ["robot.base_pose.translation=[0.1, -0.2, 0.05]", "robot.base_pose.rpy=[0.0, 0.0, 0.3]"]),
    ],
)
def test_mujoco_model_is_drakes(name, overrides):
    """The tcp, the characteristic points and every constraint's sigma agree with Drake's to 1e-9, the
    robot standing where its scenario places it."""
    scenario = LoadScenario(name, overrides=overrides)
    peer = MinkPeer(scenario)
    kinematics = MakeKinematics(scenario.robot, peer._drake.plant, peer._drake._instance)
    workspace = WorkspaceConstraints(scenario.path_conditioning)
    configuration = ConfigurationConstraints(scenario.redundancy_resolution)
    rng = np.random.default_rng(1)
    q0 = np.asarray(scenario.robot.q0)
    for q in [q0, *(q0 + rng.normal(scale=0.4, size=q0.shape) for _ in range(4))]:
        peer.set_positions(q)
        kinematics.set_positions(q)
        assert np.abs(peer.tcp_position() - kinematics.tcp_position()).max() <= 1e-9
        assert np.abs(peer.points() - kinematics.point_positions()).max() <= 1e-9
        empty = (np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)))
        sigma_pc = EvaluateAll(workspace, kinematics.tcp_position(), empty)[0]
        sigma_rr = EvaluateAll(configuration, kinematics, (np.zeros(0),) * 3)[0]
        np.testing.assert_allclose(peer.sigma(), np.concatenate([sigma_pc, sigma_rr]), rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_mink_holds_the_constraints_and_tracks(name):
    """2 s in the robot loop: every plane, the cone, the joint ranges and speeds held; its tcp follows the
    reference as the QP baseline's does (the same task under the same constraints)."""
    scenario = LoadScenario(name, overrides=["simulation.duration_max=2.0"])
    mink = SimulateBaseline(scenario, "mink")
    after = mink.t > 1.0
    assert mink.signals["status"].sum() == 0  # every QP solved
    assert mink.configuration_sigma[after].max() <= 1e-3
    assert mink.workspace_sigma[after].max() <= 1e-3
    assert mink.configuration_sigma[after].max() > -0.01  # the constraints were binding
    qdot_max = np.asarray(scenario.limits.qdot_max)
    assert (np.abs(mink.signals["qdot_d"]) <= qdot_max + 1e-5).all()  # the commanded speeds
    qp = SimulateBaseline(scenario, "qp")
    e_mink = np.linalg.norm(mink.signals["e_p"], axis=1)
    e_qp = np.linalg.norm(qp.signals["e_p"], axis=1)
    # The same optimum as the QP baseline's OSQP on Drake's kinematics, tick by tick (the flower leaves
    # the canvas and outruns the joint speeds: neither tracks it exactly, both as closely as allowed).
    assert np.abs(e_mink - e_qp).max() <= 0.003  # m
    assert e_mink[after].max() < e_mink[0]  # it closed on the reference from its start
