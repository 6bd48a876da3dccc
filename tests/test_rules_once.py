"""Each rule on a block's arguments is written once, in the block (or constraint) it holds: a
library user calling the constructor and a scenario applied by ``AddTrackingControl`` get the same
rule and the same text, the scenario's naming its field where the library's names the class."""

from __future__ import annotations

import re

import pytest

from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.blocks.path_conditioning import PathConditioning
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
from sm_drake.diagram import ValidateScenario
from sm_drake.load import LoadScenario
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.plant import MakeRobotModel
from sm_drake.scenario import ArgumentError, Checker, ScenarioError

T = 0.0005
PUMA = RobotKinematics.Puma560


def _controller(**kwargs):
    plant, robot = MakeRobotModel(LoadScenario().robot)
    return JointController(plant, robot, **kwargs)


# (the library's call, its argument as named there, the override, the scenario's field)
RULES = [
    # The bound factor, the amplitudes, the filters' cut-offs
    (lambda: PathConditioning([], amplitude_bound_factor=0.5), "amplitude_bound_factor",
     "path_conditioning.amplitude_bound_factor=0.5", "path_conditioning.amplitude_bound_factor"),
    (lambda: RedundancyResolution(PUMA(), [], amplitude_bound_factor=0.5), "amplitude_bound_factor",
     "redundancy_resolution.amplitude_bound_factor=0.5", "redundancy_resolution.amplitude_bound_factor"),
    (lambda: PathConditioning([], amplitude=-1.0), "amplitude",
     "path_conditioning.amplitude=-1", "path_conditioning.amplitude"),
    (lambda: RedundancyResolution(PUMA(), [], amplitude=-5.0), "amplitude",
     "redundancy_resolution.amplitude=-5", "redundancy_resolution.amplitude"),
    (lambda: SpeedAutoRegulation([], num_velocities=6, alpha=100000.0), "alpha",
     "speed_auto_regulation.alpha=100000", "speed_auto_regulation.alpha"),
    (lambda: SpeedAutoRegulation([], num_velocities=6, f_initial=2.0), "f_initial",
     "speed_auto_regulation.f_initial=2", "speed_auto_regulation.f_initial"),
    (lambda: RedundancyResolution(PUMA(), [], phi_velocity="fast"), "phi_velocity",
     "redundancy_resolution.phi_velocity=fast", "redundancy_resolution.phi_velocity"),
    (lambda: RedundancyResolution(PUMA(), [], max_damping=0.0), "max_damping",
     "redundancy_resolution.max_damping=0", "redundancy_resolution.max_damping"),
    # The SAA's margins and speed limits (the limits section's values)
    (lambda: WorkspaceSpeed(0.6, margin=1.0), "margin",
     "speed_auto_regulation.p_dot_margin=1", "speed_auto_regulation.p_dot_margin"),
    (lambda: JointSpeed([1.0] * 6, margin=-0.1), "margin",
     "speed_auto_regulation.qdot_margin=-0.1", "speed_auto_regulation.qdot_margin"),
    (lambda: WorkspaceSpeed(0.0), "p_dot_max", "limits.p_dot_max=0", "limits.p_dot_max"),
    (lambda: JointSpeed([1.0, 0.0, 1.0, 1.0, 1.0, 1.0]), "qdot_max[1]",
     "limits.qdot_max=[1, 0, 1, 1, 1, 1]", "limits.qdot_max[1]"),
    (lambda: RedundancyResolution(PUMA(), [], qdot_max=[1.0, 0.0, 1.0, 1.0, 1.0, 1.0]), "qdot_max[1]",
     "limits.qdot_max=[1, 0, 1, 1, 1, 1]", "limits.qdot_max[1]"),
    # The constraints: plane order, K > 0, the cone, the joint ranges
    (lambda: WorkspacePlanes.Canvas(-0.5, -0.37, 0.177, -0.123, 0.03), "y_a",
     "path_conditioning.constraints.0.y_a=-0.5", "path_conditioning.constraints[0].y_a"),
    (lambda: WorkspacePlanes.Canvas(0.07, -0.37, 0.177, -0.123, 0.0), "K",
     "path_conditioning.constraints.0.K=0", "path_conditioning.constraints[0].K"),
    (lambda: PointPlanes.Walls(0.01, 0.5, range(6), 0.1), "y_e",
     "redundancy_resolution.constraints.0.y_f=0.5", "redundancy_resolution.constraints[0].y_e"),
    (lambda: PointPlanes.Walls(0.01, -0.26, range(6), 0.0), "K",
     "redundancy_resolution.constraints.0.K=0", "redundancy_resolution.constraints[0].K"),
    (lambda: ToolCone(4.0, 0.03), "beta_max",
     "redundancy_resolution.constraints.2.beta_max=4", "redundancy_resolution.constraints[2].beta_max"),
    (lambda: JointLimits([0.0] * 5, [1.0, 2.0], 0.1), "dq_max",
     "redundancy_resolution.constraints.1.dq_max=[1, 2]", "redundancy_resolution.constraints[1].dq_max"),
    # The sensors, the joint controller, the kinematic controller, the gun
    (lambda: SensorHold(6, 6, latency_ticks=2), "latency_ticks",
     "perturbation.latency_ticks=2", "perturbation.latency_ticks"),
    (lambda: SensorHold(6, 6, noise_std=(-1.0, 0.0)), "noise_std[0]",
     "perturbation.sensor_noise_q=-1", "perturbation.sensor_noise_q"),
    (lambda: SensorHold(6, 6, sample_period=0.0052, period=T), "sample_period",
     "joint_controller.period=0.0052", "joint_controller.period"),
    (lambda: _controller(mass_scales=[-1.0]), "mass_scales[0]",
     "perturbation.mass_scales=[-1]", "perturbation.mass_scales[0]"),
    (lambda: _controller(mass_scales=[1.0, 1.0]), "mass_scales",
     "perturbation.mass_scales=[1, 1]", "perturbation.mass_scales"),
    (lambda: _controller(gain_error=-1.0), "gain_error",
     "perturbation.gain_error=-1", "perturbation.gain_error"),
    (lambda: _controller(K_dj=0.0), "K_dj", "joint_controller.K_dj=0", "joint_controller.K_dj"),
    (lambda: KinematicController(PUMA(), K_p=0.0), "K_p",
     "kinematic_controller.K_p=0", "kinematic_controller.K_p"),
    (lambda: SprayGun(error_threshold=0.0, p_dot_max=0.6), "error_threshold",
     "spray_gun.error_threshold=0", "spray_gun.error_threshold"),
]  # fmt: skip


# Another argument a rule's text names, as each side names it.
REFERS = {"joint_controller.period=0.0052": {"period": "simulation.algorithm_period"}}


@pytest.mark.parametrize(("make", "argument", "override", "field"), RULES, ids=[r[2] for r in RULES])
def test_a_rule_says_the_same_to_a_library_user_and_to_a_scenario(make, argument, override, field):
    with pytest.raises(ArgumentError) as library:
        make()
    owner, refers = library.value.owner, REFERS.get(override, {})
    rest = library.value.rest  # " = <value>: expected <...>", other arguments as {name}
    assert set(library.value.refers) == set(refers)
    assert str(library.value) == f"{owner}: {argument}{rest.format(**{n: n for n in refers})}"
    assert rest.startswith(" = ") and ": expected " in rest and "\n" not in rest
    assert isinstance(library.value, ValueError)  # a library user may catch it as one
    with pytest.raises(ScenarioError) as scenario:
        ValidateScenario(LoadScenario(overrides=[override]))
    assert str(scenario.value) == f"{field}{rest.format(**refers)}"


def test_validation_is_the_build_so_a_rule_added_to_a_block_is_validated(monkeypatch):
    """ValidateScenario is a dry build: a rule a block's constructor gains is applied with no list to edit."""
    ValidateScenario(LoadScenario())
    constructor = SprayGun.__init__

    def stricter(self, **kwargs):
        constructor(self, **kwargs)
        threshold = kwargs["error_threshold"]
        Checker("SprayGun").require("error_threshold", threshold, threshold > 1.0, "a new rule's value")

    monkeypatch.setattr(SprayGun, "__init__", stricter)
    message = "spray_gun.error_threshold = 0.02: expected a new rule's value"
    with pytest.raises(ScenarioError, match=re.escape(message)):
        ValidateScenario(LoadScenario(overrides=["spray_gun.error_threshold=0.02"]))
