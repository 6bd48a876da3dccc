"""sm-drake layout: a Foxglove layout made from each log's own channels, for every kind of log."""

from __future__ import annotations

import json

import pytest
from conftest import cli
from layouts import TOOLS, CheckLayout

from sm_drake.load import LoadScenario
from sm_drake.log.foxglove_layout import LayoutOf
from sm_drake.log.mcap_reader import ReadSignalLog
from sm_drake.run.simulate import simulate

SHORT = "simulation.duration_max=0.3"
NONE = ["redundancy_resolution.constraints=[]", "path_conditioning.constraints=[]"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("layouts")
    runs = {
        "default": LoadScenario(overrides=[SHORT]),
        "second robot": LoadScenario("arm4r_flower", overrides=[SHORT]),
        "no constraints": LoadScenario(overrides=[SHORT, *NONE]),
    }
    paths = {}
    for name, scenario in runs.items():
        paths[name] = folder / f"{name.replace(' ', '_')}.mcap"
        simulate(scenario, log_path=paths[name])
    return paths


def _Paths(layout) -> set[str]:
    return {p["value"] for c in layout["configById"].values() for p in c.get("paths", [])}


@pytest.mark.parametrize("name", ["default", "second robot", "no constraints"])
def test_every_path_of_a_logs_layout_resolves_in_it(logs, name):
    log = ReadSignalLog(logs[name])
    layout = LayoutOf(log)
    assert CheckLayout(layout, log) >= 10
    assert "3D!sm_drake" in layout["configById"]
    # What the commands make it from: each channel's first message only.
    first = ReadSignalLog(logs[name], first=True)
    assert all(len(t) == 1 for t in first.times.values()) and set(first.times) == set(log.times)
    assert LayoutOf(first) == layout


def test_the_layout_follows_the_robot_and_the_constraints(logs):
    default, arm = (LayoutOf(ReadSignalLog(logs[n])) for n in ("default", "second robot"))
    assert "/robot.qdot[5]" in _Paths(default) and "/robot.qdot[4]" not in _Paths(arm)  # 6 and 4 joints
    active = {p["label"] for p in default["configById"]["Plot!rrs_active"]["paths"]}
    assert {"active p1e", "active q5", "active or"} <= active  # named after the constraints record
    none = LayoutOf(ReadSignalLog(logs["no constraints"]))
    assert "Plot!rrs_active" not in none["configById"] and "Plot!pca" in none["configById"]
    assert not any("active" in p for p in _Paths(none))  # no constraint: no active series
    titles = [c["foxglovePanelTitle"] for c in default["configById"].values()]
    assert "Tracking error e_p [m]" in titles and "Joint speeds (Fig. 12c): qdot [rad/s]" in titles


def test_the_shipped_layout_is_the_one_sm_drake_layout_makes(logs):
    shipped = json.loads((TOOLS / "foxglove_layout.json").read_text())
    assert shipped == LayoutOf(ReadSignalLog(logs["default"]))


@pytest.mark.slow
def test_the_layout_command_writes_beside_the_log_and_never_over_a_file(logs, tmp_path):
    out = tmp_path / "mine.layout.json"
    command = ["layout", logs["default"], "--out", out]
    first = cli(*command)
    assert first.returncode == 0, first.stderr
    assert json.loads(out.read_text()) == LayoutOf(ReadSignalLog(logs["default"]))
    again = cli(*command)
    assert again.returncode == 2 and "pass --overwrite" in again.stderr
    missing = cli("layout", str(tmp_path / "none.mcap"))
    assert missing.returncode == 2 and missing.stderr.strip().startswith("sm-drake: error:")


@pytest.mark.slow
def test_a_run_writes_its_layout_beside_its_log_and_checks_it_first(tmp_path):
    log = tmp_path / "run.mcap"
    command = ["run", "--layout", "--out", log, "--set", SHORT]
    result = cli(*command)
    assert result.returncode == 1, result.stderr  # 0.3 s: not completed
    layout = tmp_path / "run.layout.json"
    assert f"layout: {layout}" in result.stdout
    assert json.loads(layout.read_text()) == LayoutOf(ReadSignalLog(log))
    # An existing layout is an output like the log: refused before anything runs, the log untouched.
    log.unlink()
    again = cli(*command)
    assert again.returncode == 2 and "pass --overwrite" in again.stderr and not log.exists()


def test_a_channel_of_your_own_gets_a_plot_of_its_own(tmp_path):
    """examples/log_your_own_diagram.py's channel, beside the scheme's."""
    import math

    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import FirstOrderLowPassFilter

    from sm_drake.diagram import AddTrackingControl
    from sm_drake.log.tracking_log import AddTrackingLog

    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, LoadScenario())
    smooth = builder.AddSystem(FirstOrderLowPassFilter(time_constant=1 / (2 * math.pi * 10), size=3))
    builder.Connect(handles.kinematic_controller.GetOutputPort("p_dot"), smooth.get_input_port())
    log = AddTrackingLog(
        builder, handles, channels={"tcp_filtered": (smooth.get_output_port(), [("p_dot", 3, "m/s")])}
    )
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    path = tmp_path / "mine.mcap"
    with log.Open(path):
        simulator.AdvanceTo(0.1)
    signals = ReadSignalLog(path)
    layout = LayoutOf(signals)
    CheckLayout(layout, signals)
    mine = layout["configById"]["Plot!channel_tcp_filtered"]
    assert mine["foxglovePanelTitle"] == "/tcp_filtered [m/s]"
    assert [p["value"] for p in mine["paths"]] == [f"/tcp_filtered.p_dot[{i}]" for i in range(3)]
