"""The command line's contract under generated hostile invocations.

Hypothesis draws a command, its output paths (new, existing, a folder, under a file, one path
twice, a dangling link), --overwrite or not, and scenario overrides (good, bad, garbage), and
runs sm-drake as a process. Whatever it draws: the exit code is a documented one, an exit 2 is
one line on stderr, there is never a traceback, a file that existed is unchanged unless
--overwrite was given, and the log a run or plan wrote opens whole.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import cli
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from sm_drake.cli.exits import EXIT_CODES

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

SHORT = "simulation.duration_max=0.02"
OVERRIDES = st.sampled_from(
    [
        SHORT,
        "simulation.duration_max=0.05",
        "path.radius=0.2",
        "simulation.algorithm_period=0",
        "simulation.trap_time=-1",
        "speed_auto_regulation.lambda_dot_d=1e308",
        "robot.qdot0=[1e100, 0, 0, 0, 0, 0]",
        "redundancy_resolution.constraints.0.points=[9]",
        "name=../../escape",
        "spray_gun.nozzle_frame=nope",
        "no.such.field=1",
        "path.radius=[",
        "=",
    ]
) | st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=30)
PLACES = ["new.mcap", "existing.mcap", "folder", "file/under.mcap", "dangling.mcap", "second.html"]


def _lay_out(root: Path) -> dict[Path, bytes]:
    """The folder a user has: files that must survive anything but --overwrite."""
    (root / "folder").mkdir()
    (root / "folder" / "index.html").write_bytes(b"a user's page")
    (root / "existing.mcap").write_bytes(b"a user's file")
    (root / "file").write_bytes(b"not a folder")
    os.symlink(root / "nowhere" / "x", root / "dangling.mcap")
    return {p: p.read_bytes() for p in root.rglob("*") if p.is_file() and not p.is_symlink()}


@st.composite
def invocations(draw):
    command = draw(st.sampled_from(["run", "plan", "figures", "repair"]))
    out = draw(st.sampled_from(PLACES))
    args = [command]
    if command in ("figures", "repair"):
        args += [draw(st.sampled_from(["existing.mcap", "new.mcap", "folder"])), "--out", out]
        if command == "figures" and draw(st.booleans()):
            args.append("--overwrite")
        return args
    args += ["--out", out]
    if draw(st.booleans()):
        args += ["--html" if command == "run" else "--csv", draw(st.sampled_from(PLACES))]
    if draw(st.booleans()):
        args.append("--overwrite")
    for override in draw(st.lists(OVERRIDES, max_size=2)):
        args += ["--set", override]
    return [*args, "--set", SHORT]  # every run stays short


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(args=invocations())
@example(args=["run", "--out", "new.mcap", "--html", "existing.mcap", "--overwrite", "--set", SHORT])
def test_hostile_invocations_keep_the_contract(args, tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    before = _lay_out(root)
    result = cli(*args, cwd=root)
    stderr = result.stderr
    assert result.returncode in EXIT_CODES, (args, result.returncode, stderr)
    assert "Traceback" not in stderr, (args, stderr)
    if result.returncode == 2:
        assert stderr.count("\n") == 1 and stderr.startswith("sm-drake: error: "), (args, stderr)
    if "--overwrite" not in args:
        for path, content in before.items():
            assert path.read_bytes() == content, (args, path)
    log = root / args[args.index("--out") + 1]
    if args[0] in ("run", "plan") and result.returncode != 2 and log.is_file() and not log.is_symlink():
        with open(log, "rb") as f:  # the log a run wrote is whole: its summary and CRCs read
            assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) > 0, args
