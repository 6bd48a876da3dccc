"""The scripts in examples/ run as a user runs them (their own process), and do what they say."""

from __future__ import annotations

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli
from mcap.reader import make_reader

from sm_drake.load import LoadScenario
from sm_drake.log.mcap_reader import ReadSignalLog
from sm_drake.scenario import DumpScenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(script: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_example_is_tested_here():
    tested = set(re.findall(r'_run\("(\w+\.py)"', Path(__file__).read_text()))
    assert tested == {path.name for path in EXAMPLES.glob("*.py")}


@pytest.mark.slow
def test_tap_any_signal_reads_ports_by_name():
    out = _run("tap_any_signal.py")
    assert re.search(r"sigma_p6f: largest -0\.\d+ m", out)  # the wall f near the nozzle, as in Fig. 10
    assert float(re.search(r"largest \|qdot_d\| sent: ([\d.]+)", out).group(1)) < 1.05


@pytest.mark.slow
def test_your_own_constraint_keeps_the_elbow_out_of_the_lamp_and_still_paints():
    out = _run("your_own_constraint.py")
    without, with_it = (float(x) for x in re.findall(r"comes ([+-][\d.]+) mm into", out))
    errors = [float(x) for x in re.findall(r"tracking error ([\d.]+) mm", out)]
    assert without > 20  # the elbow's own path crosses the sphere
    assert with_it < 1  # kept out (to within the sliding mode's chattering)
    assert errors[1] < 1.2 * errors[0]  # in the null space: the tcp tracks as before


@pytest.mark.slow
def test_another_robot_is_the_packaged_panda_scenario_and_runs():
    out = _run("another_robot.py")
    assert "my_panda" in out and "above its limit + 5% for 0.000 s" in out
    written = runpy.run_path(str(EXAMPLES / "another_robot.py"), run_name="not_main")["scenario"]
    packaged = LoadScenario("panda_wall_painting")
    packaged.name, packaged.simulation.duration_max = written.name, written.simulation.duration_max
    assert DumpScenario(written) == DumpScenario(packaged)


@pytest.mark.slow
def test_log_your_own_diagram_writes_a_log_figures_reads(tmp_path):
    log = tmp_path / "mine.mcap"
    _run("log_your_own_diagram.py", str(log))
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {channel.topic for channel in summary.channels.values()}
    assert {"/tcp_filtered", "/redundancy_resolution", "/robot", "/tf", "/scene"} <= topics
    counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
    assert counts["/tcp_filtered"] == counts["/robot"] == 4001  # every tick of 2 s
    done = cli("figures", str(log), "--out", str(tmp_path / "figures"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "figures" / "index.html").is_file()


@pytest.mark.slow
def test_two_schemes_run_side_by_side_each_to_a_log_figures_reads(tmp_path):
    out = _run("two_schemes.py", str(tmp_path))
    errors = dict(re.findall(r"(\w+/) \w+: largest tracking error after 1 s ([\d.]+) mm", out))
    assert set(errors) == {"left/", "right/"} and all(float(e) < 10 for e in errors.values())
    for side, scenario in (("left", "puma560_spray_painting"), ("right", "arm4r_flower")):
        log = ReadSignalLog(tmp_path / f"{side}.mcap")
        assert log.metadata["scheme"] == {"prefix": f"{side}/"}
        assert f"name: {scenario}" in log.metadata["scenario"]["yaml"]
        assert len(log.times["/robot"]) == 4001  # every tick of 2 s
    done = cli("figures", str(tmp_path / "right.mcap"), "--out", str(tmp_path / "f"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "f" / "index.html").is_file()


@pytest.mark.slow
def test_your_own_path_is_followed_to_its_end():
    out = _run("your_own_path.py")
    end = re.search(r"lambda in \[0, ([\d.]+)\] m", out).group(1)
    assert f"lambda reached {end} at t = " in out  # the run ended at the trajectory's end
    assert float(re.search(r"max ([\d.]+) mm", out).group(1)) < 5.0
