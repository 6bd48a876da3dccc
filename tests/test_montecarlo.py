"""Monte Carlo studies on a Dask cluster, and the perturbations they draw."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import threading
import time

import numpy as np
import pytest
from conftest import SM_DRAKE, cli

from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.sensor_hold import SensorHold
from sm_drake.load import LoadScenario
from sm_drake.robot.models import MakePlant
from sm_drake.studies.montecarlo import MASS_ERROR, RunStudy, SampleScenarios


def test_perturbations_are_seeded_and_within_their_ranges():
    base = LoadScenario()
    first, again, other = (
        SampleScenarios(base, 6, 1),
        SampleScenarios(base, 6, 1),
        SampleScenarios(base, 6, 2),
    )
    assert [s.perturbation for s in first] == [s.perturbation for s in again]
    assert [s.perturbation for s in first] != [s.perturbation for s in other]
    for s in first:
        assert len(s.perturbation.mass_scales) == 7  # the base and links 1-6
        assert all(abs(f - 1) <= MASS_ERROR for f in s.perturbation.mass_scales)
        assert s.perturbation.latency_ticks in (0, 1)
    assert base.perturbation.mass_scales == []  # the base is not touched


def test_the_controller_model_error_scales_the_dynamics(poses):
    q = poses["q0"]
    torques = []
    for scales in ((), [1.2] * 7):
        plant, instance = MakePlant()
        block = JointController(plant, instance, mass_scales=scales)
        context = block.CreateDefaultContext()
        block.GetInputPort("qdot_d").FixValue(context, np.zeros(6))
        block.GetInputPort("state").FixValue(context, np.concatenate([q, np.zeros(6)]))
        torques.append(block.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()[12:])
    np.testing.assert_allclose(torques[1], 1.2 * torques[0], rtol=1e-9, atol=1e-12)  # gravity alone, at rest


def test_sensor_noise_and_latency():
    hold = SensorHold(1, 1, sample_period=0.005, period=0.0005, noise_std=(0.1, 0.0), latency_ticks=1, seed=3)
    context = hold.CreateDefaultContext()
    samples = []
    for k in range(21):
        hold.GetInputPort("state").FixValue(context, [float(k), 0.0])
        samples.append(hold.GetOutputPort("q").Eval(context)[0])
        context.SetDiscreteState(hold.EvalUniquePeriodicDiscreteUpdate(context))
    # Tick 10 samples the state of tick 9 (one tick late), plus noise of 0.1 rad.
    assert abs(samples[10] - 9.0) < 0.5 and samples[10] != 9.0
    assert samples[10] == samples[19] and abs(samples[20] - 19.0) < 0.5


@pytest.mark.slow
def test_a_small_study_on_a_local_cluster():
    base = LoadScenario(overrides=["simulation.duration_max=1.0"])
    study = RunStudy(base, runs=3, seed=5, workers=2)
    assert study.workers == 2 and study.scheduler == "local cluster"
    assert [row["name"] for row in study.rows] == [f"puma560_spray_painting.mc{i}" for i in range(3)]
    assert {row["outcome"] for row in study.rows} <= {"completed", "incomplete", "trapped", "non-finite"}
    for row in study.rows:
        assert row["outcome"] == "incomplete"  # 1 s does not finish the path
        assert np.isfinite(row["error_max"]) and row["error_max"] < 0.2
    text = study.format()
    assert "3 runs on 2 Dask workers (local cluster)" in text and "error_max" in text


@pytest.mark.slow
def test_montecarlo_command_refuses_bad_input():
    result = cli("montecarlo", "--runs", "0")
    assert result.returncode == 2
    assert result.stderr.strip().endswith("--runs 0: expected 1 to 100,000")


@pytest.mark.parametrize(
    "override",
    ["perturbation.latency_ticks=2", "perturbation.mass_scales=[1, 0]", "perturbation.gain_error=-1"],
)
def test_bad_perturbations_are_refused(override):
    from sm_drake.diagram import ValidateScenario
    from sm_drake.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="perturbation"):
        ValidateScenario(LoadScenario(overrides=[override]))


def test_a_run_that_fails_otherwise_is_reported_and_the_study_goes_on():
    from sm_drake.studies.montecarlo import RunOne, Study

    broken = LoadScenario(overrides=["robot.model=missing.urdf"])
    row = RunOne(broken)
    assert row["outcome"].startswith("error: ") and "missing.urdf" in row["outcome"]
    text = Study(rows=[row], workers=1, scheduler="here").format()
    assert "completed 0 of 1" in text and "failed 1: " in text


@pytest.mark.slow
def test_a_run_whose_worker_dies_every_time_is_an_error_and_the_other_runs_are_kept():
    """A run that kills its worker process on every try (Dask gives up: KilledWorker) is one row."""

    def die_on_the_second(scenario):  # run on the worker, shipped by value
        import os

        if scenario.name.endswith(".mc1"):
            os._exit(9)
        return {"name": scenario.name, "outcome": "completed", "task_time": 1.0}

    base = LoadScenario(overrides=["simulation.duration_max=0.1"])
    study = RunStudy(base, runs=3, seed=1, workers=2, run=die_on_the_second)
    outcomes = [row["outcome"] for row in study.rows]
    assert outcomes[0] == outcomes[2] == "completed"
    assert outcomes[1].startswith("error: KilledWorker: its worker died on every try")
    assert "completed 2 of 3" in study.format() and "failed 1: " in study.format()


@contextlib.contextmanager
def _Server(answer: bytes | None):
    """A TCP server on a free port that reads what comes and answers ``answer`` (None: never)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    stop = threading.Event()
    held = []

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                peer, _ = server.accept()
            except OSError:
                continue
            held.append(peer)
            if answer is not None:
                with contextlib.suppress(OSError):
                    peer.recv(1 << 16)
                    peer.sendall(answer)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1]
    finally:
        stop.set()
        thread.join()
        for peer in held:
            peer.close()
        server.close()


@pytest.mark.slow
def test_every_wait_of_a_study_is_bounded(monkeypatch):
    """A scheduler that cannot be reached, or has no worker, is a one-line error in bounded time."""
    from dask.distributed import LocalCluster

    from sm_drake.studies import montecarlo
    from sm_drake.studies.montecarlo import ClusterError, RunStudy

    monkeypatch.setattr(montecarlo, "CONNECT_TIMEOUT_S", 2.0)
    monkeypatch.setattr(montecarlo, "WORKERS_TIMEOUT_S", 2.0)
    scenario = LoadScenario(overrides=["simulation.duration_max=0.1"])
    with pytest.raises(ClusterError, match=r"no Dask scheduler at tcp://127\.0\.0\.1:1"):
        RunStudy(scenario, 1, address="tcp://127.0.0.1:1")
    for answer in (None, b"HTTP/1.0 400 Bad Request\r\n\r\n<html>no</html>"):  # silent; not Dask
        with _Server(answer) as port, pytest.raises(ClusterError, match=f"no Dask scheduler at .*:{port}"):
            RunStudy(scenario, 1, address=f"tcp://127.0.0.1:{port}")
    with (
        LocalCluster(n_workers=0, dashboard_address=None) as empty,
        pytest.raises(ClusterError, match="has no worker after 2 s"),
    ):
        RunStudy(scenario, 1, address=empty.scheduler_address)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--workers", "-1"], "--workers -1: expected 1 to 256"),
        (["--seed", "-1"], "--seed -1: expected a whole number >= 0"),
        (["--runs", "100000000"], "--runs 100000000: expected 1 to 100,000"),
        (["--scheduler", "foo://x"], "--scheduler foo://x: expected a Dask address such as tcp://host:8786"),
    ],
)
def test_study_arguments_are_checked_before_any_cluster_starts(args, message):
    result = cli("montecarlo", *args)
    assert result.returncode == 2 and result.stderr == f"sm-drake: error: {message}\n"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code", "word", "group"),
    [(signal.SIGINT, 130, "interrupted", True), (signal.SIGTERM, 143, "terminated", False)],
    ids=["ctrl-c to the terminal's process group", "sigterm"],
)
def test_a_study_stops_on_a_signal_in_one_line_with_its_workers(sig, code, word, group):
    """Ctrl-C (to the whole process group) and SIGTERM stop a study in one line: no Dask worker's
    traceback or note, no leaked semaphore of the cluster."""
    process = subprocess.Popen(
        [*SM_DRAKE, "montecarlo", "--runs", "4", "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a process group of its own, as a terminal's job is
    )
    try:
        err_lines = []
        for line in process.stderr:  # wait until the runs are under way
            err_lines.append(line)
            if "runs..." in line:
                break
        time.sleep(3.0)
        if group:
            os.killpg(process.pid, sig)  # the terminal sends Ctrl-C to every process of the job
        else:
            process.send_signal(sig)
        out, err = process.communicate(timeout=240)  # a hang fails here, however busy the machine
    finally:  # whatever failed, nothing this test started outlives it
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        process.stdout.close()
        process.stderr.close()
    err = "".join(err_lines) + err
    assert process.returncode == code, err
    assert err.strip().splitlines()[-1] == f"sm-drake: {word}; nothing was left half-written"
    for word_ in ("Traceback", "distributed", "leaked", "Error"):
        assert word_ not in err, err
    assert out == ""
