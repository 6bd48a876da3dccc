"""The sm-drake command line, run as a user runs it: as a process."""

from __future__ import annotations

import pytest
from conftest import cli

from sm_drake.cli import main


@pytest.mark.slow
def test_model_summary_of_the_puma():
    result = cli("model")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "model 'puma560' from package://sm_drake/puma560/puma560.urdf" in out
    assert "6 positions, 6 actuators" in out
    for frame in ("tcp", "nozzle", "flange", "wrist_centre", "link1_end"):
        assert frame in out
    assert "at q0: tcp p = [ 0.7319, -0.2498,  0.0769] m" in out


@pytest.mark.slow
def test_help_lists_the_commands():
    result = cli("--help")
    assert result.returncode == 0
    assert "model" in result.stdout


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["model", "--model", "missing.urdf"], "sm-drake: error: model file not found: missing.urdf"),
        (["model", "--poses", "missing.yaml"], "sm-drake: error: model file not found: missing.yaml"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    result = cli(*args)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.strip() == message
    assert "Traceback" not in result.stderr


def test_malformed_model_file(tmp_path, capsys):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><link name='a'></robot>")
    assert main(["model", "--model", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sm-drake: error: cannot load robot model {path}:")
    assert err.count("\n") == 1


@pytest.mark.slow
def test_unknown_command_exits_2():
    result = cli("fly")
    assert result.returncode == 2
    assert "invalid choice: 'fly'" in result.stderr


@pytest.mark.slow
def test_an_output_path_that_cannot_be_made_is_one_line_and_exit_2(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    result = cli("run", "--out", str(blocker / "run.mcap"), "--set", "simulation.duration_max=0.01")
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("sm-drake: error: ") and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr
