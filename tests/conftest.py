"""Shared fixtures: the PUMA-560 in Drake and in Corke's Robotics Toolbox; the command line as a
user runs it (:func:`cli`)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.models import LoadNamedPoses, MakePlant

SEED = 20130101
SM_DRAKE = (sys.executable, "-m", "sm_drake")  # the command, as a process
CLI_TIMEOUT = 300  # s: a run of the paper's whole scenario takes about 15 s; a hang fails here


def cli(
    *args, cwd=None, timeout: float = CLI_TIMEOUT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **options
) -> subprocess.CompletedProcess:
    """``python -m sm_drake ARGS`` run as a process in ``cwd``, its output captured as text (``stdout=``
    a file, say, sends it there); ``options`` go on to :func:`subprocess.run` (``preexec_fn=``, ...)."""
    command = [*SM_DRAKE, *map(str, args)]
    return subprocess.run(
        command, cwd=cwd, stdout=stdout, stderr=stderr, text=True, timeout=timeout, **options
    )


@pytest.fixture
def started():
    """``started(command, **popen_options)``: a process started for the test, and ended with it.

    Whatever the test ends with (a failed assertion, a timeout), each process
    it started is killed if still running, waited for, and its pipes closed:
    none outlives the test nor leaks into another's warnings.
    """
    processes: list[subprocess.Popen] = []

    def start(command, **options) -> subprocess.Popen:
        process = subprocess.Popen(command, **options)
        processes.append(process)
        return process

    yield start
    for process in processes:
        if process.poll() is None:
            process.kill()
        try:
            process.communicate(timeout=30)
        except (ValueError, OSError, subprocess.TimeoutExpired):  # pipes already read and closed
            process.wait()
        for pipe in (process.stdin, process.stdout, process.stderr):
            if pipe is not None:
                pipe.close()


@pytest.fixture(scope="session")
def puma():
    """(plant, instance) of sm-drake's PUMA-560, finalized, continuous."""
    return MakePlant()


@pytest.fixture(scope="session")
def kinematics() -> RobotKinematics:
    return RobotKinematics.Puma560()


@pytest.fixture(scope="session")
def poses() -> dict[str, np.ndarray]:
    return LoadNamedPoses()


@pytest.fixture(scope="session")
def random_configurations(puma) -> np.ndarray:
    """100 seeded configurations drawn uniformly within the joint limits, (100, 6)."""
    plant, _ = puma
    rng = np.random.default_rng(SEED)
    return rng.uniform(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits(), size=(100, 6))


@pytest.fixture(scope="session")
def default_run():
    """The paper's scenario, run once to the end for all tests that read it."""
    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate

    return simulate(LoadScenario())


@pytest.fixture(scope="session")
def short_run():
    """The first 3 s of the paper's scenario: the transient and the first constraints."""
    from sm_drake.load import LoadScenario
    from sm_drake.run.simulate import simulate

    return simulate(LoadScenario(overrides=["simulation.duration_max=3.0"]))


# Property tests: random examples while developing, a fixed set in CI (so a
# run cannot fail by chance on a case a previous run never tried).
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("ci", derandomize=True)
_hypothesis_settings.register_profile("explore", max_examples=3000)
if os.environ.get("CI"):
    _hypothesis_settings.load_profile("ci")
