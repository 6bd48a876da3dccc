"""The log survives faults: SIGKILL (repair), SIGTERM, Ctrl-C and exceptions close it."""

from __future__ import annotations

import re
import signal
import subprocess
import time

import pytest
from cases import UNREACHABLE, BreakPathSource
from conftest import SM_DRAKE, cli
from mcap.exceptions import RecordLengthLimitExceeded
from mcap.reader import make_reader

from sm_drake.files import LogExistsError
from sm_drake.load import LoadScenario
from sm_drake.log.mcap_repair import RepairError, RepairMcapLog
from sm_drake.run.simulate import FLUSH_INTERVAL_S, simulate
from sm_drake.scenario import ScenarioWarning

PROGRESS = re.compile(r"t =\s*([\d.]+) s.*\(\s*(\d+)%\)")


def _start_run(started, log, *extra):
    return started(
        [*SM_DRAKE, "run", "--out", str(log), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(process, percent: int) -> float:
    """Reads the progress lines until lambda is ``percent`` % along; returns that line's t."""
    for line in process.stderr:
        match = PROGRESS.search(line)
        if match and int(match.group(2)) >= percent:
            return float(match.group(1))
    raise AssertionError("the run ended before the wanted progress")


def _summary(path):
    with open(path, "rb") as f:
        return make_reader(f, validate_crcs=True).get_summary()


@pytest.mark.slow
def test_sigkill_halfway_then_repair_keeps_all_but_the_last_second(tmp_path, started):
    log = tmp_path / "killed.mcap"
    process = _start_run(started, log)
    t_killed = _wait_for(process, 50)  # the run has simulated at least this far
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=30)  # reaps it and closes the pipes
    with pytest.raises(RecordLengthLimitExceeded), open(log, "rb") as f:  # no footer: a reader refuses it
        make_reader(f).get_summary()
    result = cli("repair", str(log))
    assert result.returncode == 0, result.stderr
    repaired = tmp_path / "killed.repaired.mcap"
    assert f"into {repaired}" in result.stdout
    summary = _summary(repaired)
    t_last = summary.statistics.message_end_time / 1e9
    assert t_last >= t_killed - 1.0
    assert t_last >= t_killed - FLUSH_INTERVAL_S - 0.1  # what the flushing promises
    # Every block's channel holds every tick up to there, and the metadata survived.
    ticks = round(t_last / 0.0005) + 1
    counts = {c.topic: summary.statistics.channel_message_counts[i] for i, c in summary.channels.items()}
    assert counts["/redundancy_resolution"] >= ticks - 1
    assert counts["/path_source"] == counts["/robot"]
    with open(repaired, "rb") as f:
        assert {m.name for m in make_reader(f).iter_metadata()} == {"constraints", "scenario"}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [
        (signal.SIGTERM, 143, "terminated"),
        (signal.SIGINT, 130, "interrupted"),
        (signal.SIGHUP, 129, "hung up (SIGHUP)"),
    ],
)
def test_sigterm_sighup_and_ctrl_c_close_the_log(tmp_path, started, sig, code, word):
    log = tmp_path / "stopped.mcap"
    process = _start_run(started, log)
    t_stopped = _wait_for(process, 20)
    process.send_signal(sig)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code
    assert f"sm-drake: {word}; the log was closed" in err
    assert "Traceback" not in err
    assert _summary(log).statistics.message_end_time / 1e9 >= t_stopped  # valid, footer and all


@pytest.mark.slow
def test_ctrl_c_without_a_log_does_not_speak_of_one(tmp_path, started):
    """Without a log, Ctrl-C does not say 'the log was closed'."""
    process = started(
        [*SM_DRAKE, "run", "--no-log"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for(process, 20)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and "Traceback" not in err
    assert err.splitlines()[-1] == "sm-drake: interrupted; nothing was left half-written"


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.3, 1.5], ids=["loading Drake", "building the diagram"])
def test_ctrl_c_before_the_run_starts_is_one_line_and_writes_nothing(tmp_path, started, delay):
    """Ctrl-C while the command starts (imports, the model, the diagram) is one line, no traceback,
    and before the log exists it does not speak of the log as closed."""
    log = tmp_path / "never.mcap"
    process = started(
        [*SM_DRAKE, "run", "--out", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    if log.exists():  # the signal came after the log was opened: then it is whole
        assert "the log was closed" in last
        _summary(log)
    else:
        assert last in (
            "sm-drake: interrupted while starting; nothing was run",
            "sm-drake: interrupted; nothing was left half-written",
        )


def test_an_exception_during_the_run_closes_the_log(tmp_path):
    log = tmp_path / "failed.mcap"

    def fail(t, lam):
        if t >= 0.3:
            raise RuntimeError("a fault at t = 0.3 s")

    with pytest.raises(RuntimeError, match="a fault"):
        simulate(LoadScenario(overrides=["simulation.duration_max=1.0"]), progress=fail, log_path=log)
    assert _summary(log).statistics.message_end_time / 1e9 == pytest.approx(0.3, abs=0.01)


def test_repair_refuses_what_it_cannot_do(tmp_path):
    target = tmp_path / "out.mcap"
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RepairError, match="not an MCAP file"):
        RepairMcapLog(junk, target)
    with pytest.raises(RepairError, match="no log"):
        RepairMcapLog(tmp_path / "missing.mcap", target)
    target.write_bytes(b"keep")
    with pytest.raises(LogExistsError):
        RepairMcapLog(junk, target)
    assert target.read_bytes() == b"keep"
    assert not (tmp_path / "out.mcap.partial").exists()


def test_a_non_finite_value_stops_the_run_and_names_its_origin(tmp_path, monkeypatch):
    """A path that returns NaN from lambda = 0.05 on: the run stops, the log is valid up to it."""
    from sm_drake.run.simulate import NonFiniteError

    BreakPathSource(monkeypatch, after=0.05)
    log = tmp_path / "nan.mcap"
    expected = r"non-finite value found at t = [\d.]+ s, first in path_source\.p_ref"
    with pytest.raises(NonFiniteError, match=expected):
        simulate(LoadScenario(overrides=["simulation.duration_max=5.0"]), log_path=log)
    summary = _summary(log)
    assert 0.1 < summary.statistics.message_end_time / 1e9 < 2.0


@pytest.mark.slow
def test_a_trapped_run_stops_with_a_report_exit_4_and_a_valid_log(tmp_path):
    log, page = tmp_path / "trapped.mcap", tmp_path / "trapped.html"
    args = ["--scenario", "arm4r_flower", "--out", str(log), "--html", str(page)]
    for override in UNREACHABLE:
        args += ["--set", override]
    result = cli("run", *args)
    assert result.returncode == 4, result.stderr
    message = result.stderr.strip().splitlines()[-1]
    assert re.match(
        r"sm-drake: trapped at t = [\d.]+ s: lambda = [\d.]+ has not moved for 2 s; tcp at \[", message
    )
    assert "active constraints: W" in message  # the speed limit holds lambda: the error cannot close
    assert _summary(log).statistics.message_end_time / 1e9 > 2.0
    assert f"replay page up to the stop: {page}" in result.stderr  # the Meshcat replay, too
    assert "<html" in page.read_text().lower()


@pytest.mark.slow
def test_trap_detection_can_be_switched_off():
    from sm_drake.run.simulate import TrappedError

    scenario = LoadScenario("arm4r_flower", overrides=[*UNREACHABLE, "simulation.duration_max=4.0"])
    with (
        pytest.raises(TrappedError, match="has not moved for 2 s"),
        pytest.warns(ScenarioWarning, match="reach"),
    ):
        simulate(scenario)
    scenario.simulation.trap_time = 0.0
    with pytest.warns(ScenarioWarning, match="beyond its reach"):
        result = simulate(scenario)  # runs to duration_max instead
    assert not result.completed and result.simulated_time == pytest.approx(4.0)


@pytest.mark.slow
def test_a_scenario_with_no_constraints_runs_summarises_and_draws(tmp_path):
    from sm_drake.run.summary import summarize
    from sm_drake.studies.figures import DrawFigures

    log = tmp_path / "free.mcap"
    overrides = ["path_conditioning.constraints=[]", "redundancy_resolution.constraints=[]"]
    result = simulate(LoadScenario(overrides=[*overrides, "simulation.duration_max=0.3"]), log_path=log)
    summary = summarize(result)
    assert [row.block for row in summary.constraints] == ["speed_auto_regulation"] * 2
    assert len(DrawFigures(log, tmp_path / "figures")) == 8 + 1


def test_repairing_a_complete_log_copies_each_channel_once(tmp_path):
    log, copy = tmp_path / "whole.mcap", tmp_path / "copy.mcap"
    simulate(LoadScenario(overrides=["simulation.duration_max=0.05"]), log_path=log)
    report = RepairMcapLog(log, copy)
    assert report.complete
    original, repaired = _summary(log), _summary(copy)
    topics = sorted(c.topic for c in repaired.channels.values())
    assert topics == sorted(c.topic for c in original.channels.values()) and len(set(topics)) == len(topics)
    assert repaired.statistics.message_count == original.statistics.message_count == report.messages


def test_the_simulator_giving_up_is_a_fault_not_a_traceback():
    """Drake's integrator refusing a step ('Error control wants to select step smaller than minimum
    allowed') is an IntegrationError (exit 3 from the command), not a traceback."""
    import copy

    from sm_drake.run.simulate import IntegrationError, MakeTrackingDiagram, RunToLambdaEnd

    scenario = LoadScenario(overrides=["simulation.duration_max=0.1"])
    diagram, handles, _ = MakeTrackingDiagram(scenario)
    asking_too_much = copy.deepcopy(scenario)
    asking_too_much.simulation.integration_scheme = "runge_kutta3"  # a scheme that controls its error
    asking_too_much.simulation.integrator_accuracy = 1e-100  # what the validation refuses
    with pytest.raises(IntegrationError, match=r"the simulator stopped at t = 0\.\d+ s: Error control"):
        RunToLambdaEnd(diagram, handles, asking_too_much)


@pytest.mark.slow
def test_a_signal_is_acted_on_soon_even_with_a_very_short_period(started):
    """The run reports (and honours a stop) every 0.1 s of simulated time or every 200 ticks, whichever
    is sooner: at a 2 us period 0.1 s would be 50,000 ticks, about 15 s of computing."""
    process = started(
        [
            *SM_DRAKE, "run", "--no-log",
            "--set", "simulation.algorithm_period=2e-6", "--set", "simulation.duration_max=2.0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    time.sleep(4.0)  # well into the run
    sent = time.monotonic()
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert time.monotonic() - sent < 3.0
    assert process.returncode == 143 and "Traceback" not in err


def test_lambda_still_with_no_constraint_active_is_no_trap():
    """lambda asked to move slower than the trap watch sees: still, but held by nothing; the run goes on."""
    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate

    slow = ["speed_auto_regulation.lambda_dot_d=1e-4", "simulation.trap_time=0.5"]
    slow.append("simulation.duration_max=1.2")
    scenario = LoadScenario(overrides=slow)
    result = simulate(scenario)
    assert not result.completed and result.t[-1] >= 1.2 - 1e-9
