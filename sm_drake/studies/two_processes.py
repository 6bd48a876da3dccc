"""Independent jobs run by this process and a fork of it, each taking the next job not yet taken
(:func:`InTwoProcesses`): how ``sm-drake figures`` draws its eight figures on two cores.

A figure is plain Python and matplotlib over arrays the log gave, a few tenths
of a second each, and the figures are independent: two processes draw them
in about half the time. The fork shares what this process holds (the log,
read once: nothing is copied or pickled on the way in); a job's result (a
figure's path) comes back through a pipe. Where no second core or no fork is
to be had, this process runs them all, one after the other.

A stop (SIGINT, SIGHUP, SIGTERM) is this process's to handle: the fork
ignores SIGINT and SIGHUP (a terminal sends them to both) and leaves on
SIGTERM through ``SystemExit``, so that a figure it was writing is cleaned
up (each is written whole: into a helper file, then renamed); this process,
stopped, sends the fork SIGTERM and waits for it before it goes on.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import TypeVar

from sm_drake.errors import SmDrakeError

T = TypeVar("T")
_STOPS = {signal.SIGINT, signal.SIGHUP, signal.SIGTERM}
U = TypeVar("U")


class ForkFailedError(SmDrakeError, RuntimeError):
    """The second process ended without giving its results (it was killed)."""


def Cores() -> int:
    """The processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def InTwoProcesses(
    jobs: Sequence[Callable[[], T]], meanwhile: Callable[[], U], *, fork: bool | None = None
) -> tuple[list[T], U]:
    """Runs each of ``jobs`` once and ``meanwhile`` once; returns the jobs' results in order and
    ``meanwhile``'s.

    This process runs ``meanwhile`` first, then takes jobs as the fork does;
    an exception of a job, in either process, is raised here. ``fork``:
    whether to fork (default: where two cores and the fork start method are
    available, on Linux).

    Raises:
        ForkFailedError: the fork was killed before it gave its results.
    """
    if fork is None:
        fork = sys.platform == "linux" and Cores() >= 2 and len(jobs) > 1
    if not fork:
        result = meanwhile()
        return [job() for job in jobs], result
    context = multiprocessing.get_context("fork")
    taken = context.Value("i", 0)  # the next job not yet taken
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_Fork, args=(jobs, taken, send), daemon=True)
    # The stop signals held until the fork has its own handlers (it starts with this process's mask);
    # the objects so far frozen out of the garbage collector's passes, which would otherwise write to
    # every one of them in the fork (copying the pages it shares).
    held = signal.pthread_sigmask(signal.SIG_BLOCK, _STOPS)
    gc.freeze()
    try:
        process.start()
    finally:
        gc.unfreeze()
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
    send.close()  # the fork's end alone: its end of the pipe closes when it ends, however it ends
    try:
        result = meanwhile()
        results = _Take(jobs, taken)
        try:
            kind, payload = receive.recv()
        except EOFError:
            process.join()
            raise ForkFailedError(f"the second process ended (exit {process.exitcode})") from None
        if kind == "error":
            raise payload
        results.update(payload)
    except BaseException:
        process.terminate()  # a figure it was writing is cleaned up: it leaves through SystemExit
        raise
    finally:
        process.join()
        receive.close()
    return [results[i] for i in range(len(jobs))], result


def _Take(jobs: Sequence[Callable[[], T]], taken) -> dict[int, T]:
    """Runs jobs, each the next not yet taken by either process, until none is left."""
    results = {}
    while True:
        with taken.get_lock():
            index = taken.value
            taken.value += 1
        if index >= len(jobs):
            return results
        results[index] = jobs[index]()


def _Fork(jobs: Sequence[Callable[[], T]], taken, send) -> None:
    """The fork's part: jobs until none is left, then their results (or the first exception) sent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _Leave)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOPS)
    try:
        results = _Take(jobs, taken)
    except Exception as error:  # raised again in the first process
        send.send(("error", _Picklable(error)))
    else:
        send.send(("results", results))
    finally:
        send.close()


def _Leave(signum, frame):
    raise SystemExit(128 + signum)  # quietly: the first process reports the stop


def _Picklable(error: Exception) -> Exception:
    """``error``, or (if it cannot go through a pipe) a RuntimeError saying what it was."""
    import pickle

    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")
