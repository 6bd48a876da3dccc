"""The offline run without the Simulator (sm_drake/run/main_loop.py) is the Simulator's offline run, bit for
bit: ticks, signals, robot state, log messages, errors; compiled or by the blocks' own methods."""

from __future__ import annotations

import numpy as np
import pytest
from cases import UNREACHABLE
from mcap.reader import make_reader
from pydrake.systems.framework import DiagramBuilder

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.paths import FlowerPath
from sm_drake.run import main_loop
from sm_drake.run.main_loop import CompiledMainLoop, RunMainLoop
from sm_drake.run.simulate import NonFiniteError, TrappedError, simulate
from sm_drake.scenario import ScenarioWarning


def _AssertSameRun(a, b) -> None:
    """Two results of one scenario: the same ticks, robot states and signals, bit for bit."""
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.qdot, b.qdot)
    assert a.task_time == b.task_time
    assert a.signals.keys() == b.signals.keys()
    for block, signals in a.signals.items():
        for name, value in signals.items():
            np.testing.assert_array_equal(value, b.signals[block][name], err_msg=f"{block}.{name}")


def _Messages(path) -> tuple[list, list]:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    return messages, metadata


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["puma560_spray_painting", "panda_wall_painting", "panda_panel_raster", "arm4r_flower"]
)
def test_the_main_loop_is_the_simulators_offline_run_bit_for_bit(name):
    """The whole task, the paper's flower (a path the loop computes) and the Panda's raster (a path it
    asks Python for): every signal of every tick equal, not within a tolerance."""
    scenario = LoadScenario(name)
    simulated = simulate(scenario, offline=True, engine="simulator")
    looped = RunMainLoop(scenario)
    assert looped.completed
    _AssertSameRun(simulated, looped)


@pytest.mark.parametrize("name", ["puma560_spray_painting", "panda_panel_raster"])
def test_the_compiled_loop_and_the_blocks_methods_agree_bit_for_bit(name):
    scenario = LoadScenario(name, overrides=["simulation.duration_max=0.6"])
    compiled = RunMainLoop(scenario)
    by_methods = RunMainLoop(scenario, compiled=False)
    assert len(compiled.t) == 1201
    _AssertSameRun(compiled, by_methods)
    _AssertSameRun(simulate(scenario, offline=True, engine="simulator"), compiled)


def test_ticks_handed_back_to_the_blocks_methods_leave_the_run_unchanged():
    """The compiled loop hands a tick back where the RRS needs its numpy reference: here every third
    tick is taken by the blocks' methods, on the same states, and the run is the compiled one."""
    scenario = LoadScenario(overrides=["simulation.duration_max=0.3"])
    whole = RunMainLoop(scenario)
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, offline=True)
    loop = main_loop.MainLoop(scenario, builder.Build(), handles, main_loop.Watch(handles))
    run = CompiledMainLoop(handles, loop.x)
    ticks = len(whole.t)
    t_rows = np.empty(ticks)
    rows = {name: np.empty((ticks, size)) for name, size in loop.sizes.items()}
    T = scenario.simulation.algorithm_period
    for k in range(ticks):
        if k % 3 == 2:
            t_rows[k] = k * T
            loop._Tick(k, rows, k)
            run.Forget()
        else:
            assert run(k, run.Rows(t_rows, rows, k), 1) == (1, 0)
    np.testing.assert_array_equal(t_rows, whole.t)
    for name, layout_block in handles.blocks().items():
        expected = layout_block.signal_layout.unpack(rows[name])
        for signal, value in expected.items():
            np.testing.assert_array_equal(value, whole.signals[name][signal], err_msg=f"{name}.{signal}")


def test_an_offline_log_is_the_simulators_message_for_message(tmp_path):
    scenario = LoadScenario(overrides=["simulation.duration_max=0.7"])
    paths = {engine: tmp_path / f"{engine}.mcap" for engine in ("simulator", "main_loop")}
    for engine, path in paths.items():
        simulate(scenario, offline=True, log_path=path, engine=engine)
    simulated, looped = _Messages(paths["simulator"]), _Messages(paths["main_loop"])
    assert len(looped[0]) > 1400 * 9  # every tick's signals, the scene, the metadata
    assert looped == simulated


@pytest.mark.slow
def test_a_trapped_offline_run_stops_where_the_simulators_does(tmp_path):
    scenario = LoadScenario("arm4r_flower", overrides=[*UNREACHABLE, "simulation.duration_max=4.0"])
    reports, logs = {}, {}
    for engine in ("simulator", "main_loop"):
        logs[engine] = tmp_path / f"{engine}.mcap"
        with pytest.raises(TrappedError) as trapped, pytest.warns(ScenarioWarning, match="reach"):
            simulate(scenario, offline=True, engine=engine, log_path=logs[engine])
        reports[engine] = str(trapped.value)
    assert "has not moved for 2 s" in reports["main_loop"]
    assert reports["main_loop"] == reports["simulator"]
    assert _Messages(logs["main_loop"]) == _Messages(logs["simulator"])  # up to the stop


class _NotFiniteAfter(FlowerPath):
    """The paper's flower, not a number from lambda = ``after`` on once ``broken`` (a path of the user's
    own; the checks made before the run see it whole)."""

    def __init__(self, after: float):
        super().__init__()
        self.after, self.broken = after, False

    def evaluate(self, lam):
        v, dv, ddv = super().evaluate(lam)
        return (v * np.nan, dv, ddv) if self.broken and lam > self.after else (v, dv, ddv)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_non_finite_value_stops_the_main_loop_and_names_its_origin(compiled):
    scenario = LoadScenario(overrides=["simulation.duration_max=2.0"])
    builder = DiagramBuilder()
    path = _NotFiniteAfter(after=0.05)
    handles = AddTrackingControl(builder, scenario, offline=True, path=path)
    path.broken = True
    expected = (
        r"non-finite value found at t = 0\.[1-9]\d* s, first in path_source\.p_ref; the run was stopped"
    )
    with pytest.raises(NonFiniteError, match=expected):
        RunMainLoop(scenario, diagram=builder.Build(), handles=handles, compiled=compiled)


def test_the_engine_is_one_that_fits():
    scenario = LoadScenario(overrides=["simulation.duration_max=0.01"])
    with pytest.raises(ValueError, match="engine must be one of auto, simulator, main_loop"):
        simulate(scenario, engine="fast")
    with pytest.raises(ValueError, match="the Main Loop runs an offline scenario"):
        simulate(scenario, engine="main_loop")  # online: the plant's dynamics need the Simulator
    assert len(simulate(scenario, offline=True, engine="main_loop").t) == 21
