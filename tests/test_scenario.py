"""Scenario files: typed, complete, strict; overrides; the command line's run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import cli

from sm_drake.load import SCENARIOS_DIR, LoadScenario, available_scenarios
from sm_drake.run.simulate import simulate
from sm_drake.scenario import DumpScenario, Scenario, ScenarioError


def test_packaged_scenario_is_the_papers_and_the_defaults():
    """The YAML file restates every default; the defaults are Section 7.3's values."""
    scenario = LoadScenario("puma560_spray_painting")
    assert scenario == Scenario()
    assert scenario.limits.p_dot_max == 0.6
    assert scenario.path_conditioning.amplitude == 0.15
    assert scenario.redundancy_resolution.amplitude == 5.0
    assert scenario.kinematic_controller.K_p == 20.0
    assert scenario.joint_controller.K_dj == 100.0
    assert scenario.simulation.algorithm_period == 0.0005
    assert set(available_scenarios()) >= {"puma560_spray_painting", "arm4r_flower"}


def test_packaged_scenario_file_names_every_field():
    """The file restates every field, so a reader sees the whole run in one place."""
    text = (SCENARIOS_DIR / "puma560_spray_painting.yaml").read_text()

    def walk(config):
        for item in dataclasses.fields(config):
            assert f"{item.name}:" in text, f"{item.name} is missing from the scenario file"
            value = getattr(config, item.name)
            if dataclasses.is_dataclass(value):
                walk(value)

    walk(Scenario())


def test_dump_loads_back(tmp_path):
    path = tmp_path / "copy.yaml"
    original = LoadScenario(overrides=["path.radius=0.2", "redundancy_resolution.constraints.2.beta_max=0.4"])
    path.write_text(DumpScenario(original))
    assert LoadScenario(str(path)) == original


def test_unknown_keys_and_wrong_types_are_errors(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("path:\n  radious: 0.2\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: The fields \['radious'\] were unknown"):
        LoadScenario(str(path))
    path.write_text("path:\n  radius: big\n")
    with pytest.raises(ScenarioError, match="could not convert string to float"):
        LoadScenario(str(path))
    with pytest.raises(ScenarioError, match=r"no scenario 'nope'.*puma560_spray_painting"):
        LoadScenario("nope")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("path.radius", "expected key=value"),
        ("nope=1", "unknown field 'nope'; known: name, robot"),
        ("path.nope=1", "unknown field 'nope'; known: centre, radius"),
        ("redundancy_resolution.constraints.7.K=1", "'7' is not an index of a list of 3"),
        ("path.radius=abc", "could not convert string to float"),
    ],
)
def test_bad_overrides(override, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(overrides=[override])


def test_overrides_reach_nested_lists():
    scenario = LoadScenario(overrides=["redundancy_resolution.constraints.0.y_e=0.02", "name=mine"])
    assert scenario.redundancy_resolution.constraints[0].y_e == 0.02
    assert scenario.name == "mine"
    assert LoadScenario().redundancy_resolution.constraints[0].y_e == 0.01  # no sharing


def test_invalid_value_is_a_scenario_error():
    with pytest.raises(ScenarioError, match=r"constraints\[0\].y_a = -0.5: expected > y_b = -0.37"):
        simulate(LoadScenario(overrides=["path_conditioning.constraints.0.y_a=-0.5"]))


@pytest.mark.slow
def test_run_command_prints_the_summary_and_exits_0(tmp_path):
    log = tmp_path / "run.mcap"
    result = cli("run", "--out", str(log))
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "sm-drake run: puma560_spray_painting" in out
    assert "task completed: lambda reached its end at t = " in out
    for name in ("a", "b", "c", "d", "p6f", "q3", "or", "W", "J"):
        assert f" {name} " in out
    assert "real-time factor" in out
    assert "lambda = 6.283 / 6.283  (100%)" in result.stderr  # progress, not a terminal: tenths
    assert f"log: {log}" in out and log.stat().st_size > 1_000_000


@pytest.mark.slow
def test_run_exits_1_when_the_task_does_not_complete():
    result = cli("run", "--set", "simulation.duration_max=0.5", "--no-log")
    assert result.returncode == 1
    assert "task NOT completed" in result.stdout


@pytest.mark.slow
def test_run_bad_input_is_one_line_exit_2():
    result = cli("run", "--set", "path.radius=abc")
    assert result.returncode == 2
    assert result.stdout == ""
    assert (
        result.stderr.strip()
        == "sm-drake: error: override path.radius=abc: could not convert string to float: 'abc'"
    )


@pytest.mark.slow
def test_run_never_overwrites_a_log_unless_asked(tmp_path):
    log = tmp_path / "kept.mcap"
    log.write_bytes(b"precious")
    result = cli("run", "--out", str(log), "--set", "simulation.duration_max=0.01")
    assert result.returncode == 2
    assert "exists; pass --overwrite" in result.stderr
    assert log.read_bytes() == b"precious"
    result = cli("run", "--out", str(log), "--overwrite", "--set", "simulation.duration_max=0.01")
    assert result.returncode == 1  # a 10 ms run does not finish the task, but it logs
    assert log.read_bytes().startswith(b"\x89MCAP")


@pytest.mark.slow
def test_print_scenario():
    result = cli("run", "--print-scenario", "--set", "path.radius=0.2")
    assert result.returncode == 0
    assert "radius: 0.2" in result.stdout
    assert "!Walls" in result.stdout or "y_e: 0.01" in result.stdout


@pytest.mark.slow
def test_a_second_robot_through_the_same_builder():
    """A 4-joint redundant arm (models/arm4r) with its own constraints completes its task."""
    result = simulate(LoadScenario("arm4r_flower"))
    assert result.completed
    assert result.q.shape[1] == 4
    names = result.constraint_names["redundancy_resolution"]
    assert names == ("p2c", "q1", "q2", "q3", "q4", "or")
    e = np.linalg.norm(result.signals["kinematic_controller"]["e_p"], axis=1)
    assert e[result.t > 1.0].max() < 0.005
    assert result.signals["path_conditioning"]["active"].any(axis=0).all()
    assert result.signals["redundancy_resolution"]["active"][:, 0].any()  # the elbow met its ceiling
    assert result.configuration_sigma()[result.t > 1.0].max() <= 1e-3
