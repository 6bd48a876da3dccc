"""The README's examples run as written."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    assert blocks, "README.md has no Python example"
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, str(README), "exec"), namespace)
    # The example's tcp at the paper's q(0) is p_ref(0) - e_p(0) within 1 mm.
    assert abs(namespace["p"] - [0.7318, -0.2501, 0.0766]).max() < 1e-3


def test_readme_quick_start_is_two_make_targets():
    text = README.read_text()
    quick_start = text.split("## Quick start", 1)[1].split("##", 1)[0]
    (block,) = re.findall(r"```sh\n(.*?)```", quick_start, flags=re.DOTALL)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ["make run", "make test"]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "make test" in ci


def test_the_readme_exit_codes_are_the_commands():
    """The README's table of exit codes lists the codes sm_drake.cli.exits defines, each once."""
    from sm_drake.cli.exits import EXIT_CODES

    table = README.read_text().split("Its exit codes:", 1)[1].split("\n\n", 2)[1]
    rows = [line.split("|")[1].strip() for line in table.splitlines()[2:]]
    listed = [int(code) for row in rows for code in row.split(",")]
    assert sorted(listed) == sorted(EXIT_CODES)


def test_the_readme_library_snippet_is_the_tested_example():
    """The snippet that composes the blocks is examples/tap_any_signal.py's own code, which
    tests/test_examples.py runs."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    example = (README.parent / "examples" / "tap_any_signal.py").read_text()
    composing = [block for block in blocks if "AddTrackingControl" in block]
    assert composing and all(block in example for block in composing)


def _readme_commands() -> list[list[str]]:
    """Every ``sm-drake`` command of the README's shell blocks, as argv (shell variables expanded)."""
    commands, variables = [], {}
    for block in re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.DOTALL):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if not line or line.startswith("#"):
                continue
            assignment = re.fullmatch(r"(\w+)=(.*)", line)
            if assignment:
                variables[assignment.group(1)] = shlex.split(assignment.group(2))[0]
                continue
            for name, value in variables.items():
                line = line.replace(f"${name}", value)
            argv = shlex.split(line)
            if argv[0] == "sm-drake":
                commands.append(argv)
    return commands


def test_every_readme_command_parses_and_its_overrides_hold():
    """Each command of the README as written: its options exist, its scenario is packaged (or the
    user's file the README names as such), and every --set applies and passes the checks."""
    from sm_drake.cli.parser import MakeParser
    from sm_drake.diagram import ValidateScenario
    from sm_drake.load import LoadScenario, available_scenarios
    from sm_drake.scenario import DEFAULT_SCENARIO

    commands = _readme_commands()
    assert len(commands) >= 20
    parser = MakeParser()
    for argv in commands:
        if argv[1:] == ["--help"]:
            continue
        args = parser.parse_args(argv[1:])  # an unknown option or a bad value exits here
        name = getattr(args, "scenario", None) or DEFAULT_SCENARIO
        if name == "my_cell.yaml":  # the README's example of a file of your own
            continue
        assert name in available_scenarios(), argv
        ValidateScenario(LoadScenario(name, getattr(args, "overrides", [])))


@pytest.mark.slow
def test_the_readme_commands_that_need_nothing_run_as_written(tmp_path):
    command = Path(sys.executable).parent / "sm-drake"
    for argv in (["sm-drake", "--help"], ["sm-drake", "model"]):
        assert argv in _readme_commands()
        done = subprocess.run([str(command), *argv[1:]], cwd=tmp_path, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert done.stdout


def test_the_readme_path_kinds_load_as_written(tmp_path):
    """Each ``path:`` of the README's "Your own path" block is a scenario's path section that loads."""
    from sm_drake.blocks.path_source import MakePath
    from sm_drake.load import LoadScenario

    section = README.read_text().split("### Your own path", 1)[1].split("###", 1)[0]
    (block,) = re.findall(r"```yaml\n(.*?)```", section, flags=re.DOTALL)
    paths = re.split(r"\n(?=path:)", block.strip())
    assert [p.split()[1] if p.split()[1].startswith("!") else "flower" for p in paths] == [
        "flower",
        "!Waypoints",
        "!Waypoints",
        "!Raster",
    ]
    (tmp_path / "stroke.csv").write_text("x,y,z\n0.78,-0.15,0.03\n0.78,-0.05,0.10\n0.78,0.05,0.03\n")
    for i, text in enumerate(paths):
        scenario_file = tmp_path / f"s{i}.yaml"
        scenario_file.write_text(f"name: s{i}\n{text}\n")
        path = MakePath(LoadScenario(str(scenario_file)).path)
        assert path.lambda_end > path.lambda_start


def test_the_readme_robot_section_is_a_robot_section():
    """The "Your own robot" block names fields a scenario has, with values of their types (its model is
    a file of the reader's own, so it is not loaded here)."""
    from pydrake.common.yaml import yaml_load_typed

    from sm_drake.scenario import Scenario

    section = README.read_text().split("### Your own robot", 1)[1].split("###", 1)[0]
    (block,) = re.findall(r"```yaml\n(.*?)```", section, flags=re.DOTALL)
    scenario = yaml_load_typed(schema=Scenario, data=block, defaults=Scenario())  # unknown keys raise
    assert scenario.robot.packages == {"my_arm": "../my_arm"}
    assert scenario.robot.base_pose.translation == [0.4, -0.3, 0.25]
