"""Every scenario field is checked before anything runs: one line names it, nothing is written."""

from __future__ import annotations

import re

import pytest
from conftest import cli

from sm_drake.diagram import ValidateScenario
from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate
from sm_drake.scenario import ScenarioError, ScenarioWarning

BAD = [
    ("simulation.algorithm_period=0", "simulation.algorithm_period = 0.0: expected a finite number > 0 (s)"),
    ("simulation.algorithm_period=nan", "simulation.algorithm_period = nan: expected a finite number > 0"),
    ("joint_controller.period=0.0052", "joint_controller.period = 0.0052: expected a whole multiple"),
    ("speed_auto_regulation.alpha=100000", "speed_auto_regulation.alpha = 100000.0: expected alpha T << pi"),
    ("path_conditioning.alpha=-1", "path_conditioning.alpha = -1.0: expected a finite number > 0 (rad/s)"),
    ("redundancy_resolution.constraints.0.K=0", "redundancy_resolution.constraints[0].K = 0.0: expected"),
    (
        "path_conditioning.amplitude=inf",
        "path_conditioning.amplitude = inf: expected a finite number > 0 (m)",
    ),
    ("redundancy_resolution.amplitude=-5", "redundancy_resolution.amplitude = -5.0: expected"),
    ("path_conditioning.constraints.0.y_a=-0.5", "constraints[0].y_a = -0.5: expected > y_b = -0.37"),
    ("redundancy_resolution.constraints.0.y_f=0.5", "constraints[0].y_e = 0.01: expected > y_f = 0.5"),
    ("path.lambda_end=0", "path.lambda_end = 0.0: expected > path.lambda_start"),
    ("path.centre=[1, 2]", "path.centre = [1.0, 2.0]: expected a list of 3 finite numbers"),
    ("path.radius=-0.2", "path.radius = -0.2: expected a finite number > 0 (m)"),
    ("limits.qdot_max=[1, 0, 1, 1, 1, 1]", "limits.qdot_max[1] = 0.0: expected a finite number > 0"),
    ("speed_auto_regulation.f_initial=2", "speed_auto_regulation.f_initial = 2.0: expected a number in"),
    ("redundancy_resolution.constraints.0.points=[0, 7]", "points = [0, 7]: expected 1-based indices"),
    ("redundancy_resolution.constraints.1.dq_max=[1, 2]", "dq_max = [1.0, 2.0]: expected a list of 5"),
    ("redundancy_resolution.constraints.2.beta_max=4", "beta_max = 4.0: expected an angle in (0, pi)"),
    (
        "redundancy_resolution.phi_velocity=fast",
        'phi_velocity = \'fast\': expected "commanded" or "measured"',
    ),
    ("robot.tool_axis=[0, 0, 0]", "robot.tool_axis = [0.0, 0.0, 0.0]: expected a non-zero list of 3"),
    ("spray_gun.error_threshold=0", "spray_gun.error_threshold = 0.0: expected a finite number > 0 (m)"),
    # The SAA's margins and the amplitudes' bound factors.
    ("speed_auto_regulation.qdot_margin=1", "qdot_margin = 1.0: expected a fraction in [0, 1)"),
    ("speed_auto_regulation.p_dot_margin=-0.1", "p_dot_margin = -0.1: expected a fraction in [0, 1)"),
    ("redundancy_resolution.amplitude_bound_factor=0.5", "amplitude_bound_factor = 0.5: expected 0 (the"),
    ("path_conditioning.amplitude_bound_factor=nan", "amplitude_bound_factor = nan: expected 0 (the fixed"),
    # Hostile values: negative or NaN times, too many ticks, absurd speeds, names, sizes.
    ("simulation.trap_time=-1", "simulation.trap_time = -1.0: expected a number >= 0"),
    ("simulation.trap_time=.nan", "simulation.trap_time = nan: expected a number >= 0"),
    ("simulation.algorithm_period=1e-7", "expected at most 2,000,000 ticks of simulation.algorithm_period"),
    ("speed_auto_regulation.lambda_dot_d=1e308", "lambda_dot_d = 1e+308: expected at most 125.7 1/s"),
    (
        "robot.qdot0=[1e100, 0, 0, 0, 0, 0]",
        "robot.qdot0 = [1e+100, 0.0, 0.0, 0.0, 0.0, 0.0]: expected speeds",
    ),
    (
        "robot.task_joints=[joint1, joint1, joint3, joint4, joint5]",
        "robot.task_joints = ['joint1', 'joint1', 'joint3', 'joint4', 'joint5']: expected names given once",
    ),
    ("perturbation.seed=-1", "perturbation.seed = -1: expected a whole number >= 0"),
    ("name=../../x", "name = '../../x': expected letters, digits"),
    ("path_conditioning.constraints=[!Plane {name: 'x,y'}]", "constraints[0].name = 'x,y': expected letters"),
    (
        "path_conditioning.constraints=[!Plane {name: w, normal: [5e-324, 0, 0], offset: 0.3, K: 0.03}]",
        "constraints[0].normal = [5e-324, 0.0, 0.0]: expected a length that keeps offset / |normal| finite",
    ),
    pytest.param(
        "robot.q0=[" + ", ".join(["0"] * 100000) + "]",
        "robot.q0 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ...]: expected at most 1000 values, not 100000",
        marks=pytest.mark.slow,  # a list of 100,000 numbers, parsed and refused: seconds
    ),
]


@pytest.mark.parametrize(("override", "message"), BAD)
def test_bad_values_are_named(override, message):
    scenario = LoadScenario(overrides=[override])
    with pytest.raises(ScenarioError, match=re.escape(message)):
        ValidateScenario(scenario)


def test_the_packaged_scenarios_are_valid():
    for name in ("puma560_spray_painting", "arm4r_flower"):
        ValidateScenario(LoadScenario(name))  # raises on any bad field


def test_q0_of_the_wrong_size_is_an_error_and_outside_the_limits_a_warning():
    with pytest.raises(
        ScenarioError, match=r"robot.q0 = \[0.0, 0.0\]: expected 6 angles, one per position of 'puma560'"
    ):
        simulate(LoadScenario(overrides=["robot.q0=[0, 0]"]))
    outside = "robot.q0=[-0.316, 1.368, -3.9, -0.401, 0.923, 0.0]"
    with pytest.warns(
        ScenarioWarning, match=r"robot.q0\[2\] = -3.9 is outside joint3's limits \[-3.8313, 0.6897\]"
    ):
        simulate(LoadScenario(overrides=[outside, "simulation.duration_max=0.01"]))


MODEL_BAD = [  # found only once the model is loaded, with a log or without
    ("spray_gun.nozzle_frame=nope", "spray_gun.nozzle_frame: unknown frame 'nope' in model 'puma560'"),
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("override", "message"), BAD[:3] + BAD[-6:-1] + MODEL_BAD
)  # [-1]: over one argument's size
def test_the_command_line_exits_2_with_one_line_and_writes_nothing(tmp_path, override, message):
    log = tmp_path / "never.mcap"
    result = cli("run", "--set", override, "--out", str(log))
    assert result.returncode == 2
    assert result.stderr.startswith("sm-drake: error: ") and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr and message in result.stderr
    assert not log.exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "path.radius=[1,"], "sm-drake: error: override path.radius=[1,: while parsing a flow"),
        (
            ["--set", "limits.qdot_max=[1, 1]"],
            "limits.qdot_max = [1.0, 1.0]: expected one speed, or 6, one per velocity",
        ),
        (["--scenario", "{bad_yaml}"], "bad.yaml: while parsing a flow node"),
    ],
)
def test_yaml_syntax_and_size_errors_are_one_line_and_exit_2(tmp_path, args, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text("path:\n  radius: [1,\n")
    args = [arg.format(bad_yaml=bad) for arg in args]
    log = tmp_path / "never.mcap"
    result = cli("run", *args, "--out", str(log))
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and message in result.stderr
    assert not log.exists()


@pytest.mark.slow
def test_a_model_without_actuators_is_refused_in_one_line(tmp_path):
    """A URDF without transmissions (no actuators) is refused in one line, not with Drake's traceback."""
    from sm_drake.robot.models import models_dir

    urdf = (models_dir() / "puma560" / "puma560.urdf").read_text()
    bare = re.sub(r"<transmission.*?</transmission>", "", urdf, flags=re.DOTALL)
    assert bare.count("<transmission") == 0 < urdf.count("<transmission")
    path = tmp_path / "puma560_bare.urdf"
    path.write_text(bare)
    result = cli("run", "--no-log", "--set", f"robot.model={path}")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "0 actuated joints of 6" in result.stderr and "<transmission>" in result.stderr


def test_a_scenario_of_the_old_layout_says_where_the_limits_went(tmp_path):
    """Speed limits written under speed_auto_regulation: the error says they belong to limits."""
    old = tmp_path / "old.yaml"
    old.write_text("speed_auto_regulation:\n  qdot_max: [1, 1, 1, 1, 1, 1]\n")
    with pytest.raises(ScenarioError, match=r"qdot_max moved to the limits section \(limits\.qdot_max\)"):
        LoadScenario(str(old))
    with pytest.raises(ScenarioError, match=r"p_dot_max moved to the limits section \(limits\.p_dot_max\)"):
        LoadScenario(overrides=["speed_auto_regulation.p_dot_max=0.5"])
