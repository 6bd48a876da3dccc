"""docs/your_robot_and_path.md as a user follows it: its files written, its commands run, in order."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

PAGE = Path(__file__).resolve().parents[1] / "docs" / "your_robot_and_path.md"


def _blocks() -> list[tuple[str, str]]:
    return re.findall(r"```(\w+)\n(.*?)```", PAGE.read_text(), flags=re.DOTALL)


def test_the_page_runs_as_written(tmp_path):
    """The KUKA iiwa 14 of rtb-data, made Drake-ready, on a pedestal, spraying a panel by a raster:
    every file of the page written where its first line says, every command run, exit 0 each."""
    commands = []
    for kind, text in _blocks():
        first = text.splitlines()[0]
        if kind in ("python", "yaml") and re.fullmatch(r"# [\w/]+\.(py|yaml)", first):
            target = tmp_path / first[2:]
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        elif kind == "sh":
            commands += [shlex.split(line) for line in text.splitlines() if line.strip()]
    assert (tmp_path / "iiwa_cell" / "cell.yaml").is_file()
    assert [argv[:2] for argv in commands] == [
        ["python", "make_iiwa.py"],
        ["python", "find_q0.py"],
        ["sm-drake", "run"],
        ["sm-drake", "figures"],
        ["sm-drake", "layout"],
    ]
    programs = {"python": sys.executable, "sm-drake": str(Path(sys.executable).parent / "sm-drake")}
    outputs = []
    for argv in commands:
        done = subprocess.run(
            [programs[argv[0]], *argv[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, (argv, done.stderr[-2000:])
        outputs.append(done)
    q0 = re.search(r"q0 = \[(.*)\]", outputs[1].stdout).group(1)
    assert f"q0: [{q0}]" in (tmp_path / "iiwa_cell" / "cell.yaml").read_text()  # written into the scenario
    run = outputs[2]
    assert "sm-drake: note: limits.qdot_max not written: [1.4834, 1.4834, 1.7452" in run.stderr  # the URDF's
    assert "task completed" in run.stdout  # exit 0: within every limit
    error = float(re.search(r"after 1 s: max ([\d.]+) mm", run.stdout).group(1))
    assert error < 5.0
    assert len(list((tmp_path / "iiwa_cell" / "cell_figures").glob("fig*.png"))) == 8
    assert (tmp_path / "iiwa_cell" / "cell.layout.json").is_file()


def test_a_missing_package_is_one_line_that_names_the_remedy(tmp_path):
    """The page's cell without its robot.packages line: exit 2, the package and robot.packages named."""
    make = next(text for kind, text in _blocks() if text.startswith("# make_iiwa.py"))
    cell = next(text for kind, text in _blocks() if text.startswith("# iiwa_cell/cell.yaml"))
    (tmp_path / "make_iiwa.py").write_text(make)
    subprocess.run([sys.executable, "make_iiwa.py"], cwd=tmp_path, check=True, capture_output=True)
    (tmp_path / "iiwa_cell" / "cell.yaml").write_text(re.sub(r"\n  packages:[^\n]*", "", cell))
    out = tmp_path / "iiwa_cell" / "cell.mcap"
    done = subprocess.run(
        [
            str(Path(sys.executable).parent / "sm-drake"),
            "run",
            "--scenario",
            "iiwa_cell/cell.yaml",
            "--out",
            str(out),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if not line.startswith("sm-drake: note:")]
    assert len(errors) == 1, done.stderr
    assert "unknown package 'kuka_lbr_iiwa_support'; name its folder in robot.packages" in errors[0]
    assert not out.exists()
