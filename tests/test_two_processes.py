"""Jobs run by this process and a fork of it: each once, the results in order, a job's exception
raised here."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time

import pytest

from sm_drake.studies.two_processes import ForkFailedError, InTwoProcesses

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="the fork start method, on Linux")


def _job(i):
    def job():
        time.sleep(0.02)
        return i, os.getpid()

    return job


def _meanwhile():
    time.sleep(0.3)  # long enough for the fork to take jobs
    return os.getpid()


def test_each_job_runs_once_the_results_in_order_some_in_the_fork():
    results, meanwhile = InTwoProcesses([_job(i) for i in range(12)], _meanwhile, fork=True)
    assert meanwhile == os.getpid()
    assert [i for i, _ in results] == list(range(12))
    assert {pid for _, pid in results} - {os.getpid()}  # the fork ran some


def test_without_the_fork_this_process_runs_them_all():
    results, _ = InTwoProcesses([_job(i) for i in range(3)], _meanwhile, fork=False)
    assert results == [(i, os.getpid()) for i in range(3)]


def test_a_job_s_exception_in_the_fork_is_raised_here():
    parent = os.getpid()

    def fails_in_the_fork():
        if os.getpid() != parent:
            raise ValueError("drawn badly")
        return "here"

    with pytest.raises(ValueError, match="drawn badly"):
        # This process sleeps first: the fork takes the job.
        InTwoProcesses([fails_in_the_fork], _meanwhile, fork=True)


def test_a_fork_killed_before_it_gave_its_results():
    parent = os.getpid()

    def killed_in_the_fork():
        if os.getpid() != parent:
            os._exit(9)
        return "here"

    with pytest.raises(ForkFailedError, match="exit 9"):
        InTwoProcesses([killed_in_the_fork], _meanwhile, fork=True)


def test_an_exception_here_stops_the_fork():
    def fails():
        raise KeyError("meanwhile")

    with pytest.raises(KeyError):
        InTwoProcesses([_job(i) for i in range(50)], fails, fork=True)
    # The fork was stopped and waited for: none of this process's forks is left (other children of
    # the test session, a browser's or a command's, are not this function's to count).
    assert multiprocessing.active_children() == []
