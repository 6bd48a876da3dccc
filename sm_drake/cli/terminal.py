"""The command on a terminal: its standard output guarded, SIGTERM, SIGHUP and Ctrl-C turned into a
stop the run honours, progress on stderr, and warnings in one line."""

from __future__ import annotations

import signal
import sys
import time

from sm_drake.cli.exits import STOP_SIGNALS
from sm_drake.errors import SmDrakeError
from sm_drake.scenario import ScenarioNote


class StdoutError(SmDrakeError, OSError):
    """Writing the standard output failed: not bad input, and nothing the command wrote is lost."""


class GuardedStdout:
    """sys.stdout, with its write errors told apart from those of the command's own files."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except OSError as error:
            raise StdoutError(error.errno, error.strerror) from None

    def flush(self):
        try:
            self._stream.flush()
        except OSError as error:
            raise StdoutError(error.errno, error.strerror) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


def ShowWarning(message, category, filename, lineno, file=None, line=None):
    """The command's ``warnings.showwarning``: one line on stderr (a :class:`ScenarioNote` as a note)."""
    kind = "note" if issubclass(category, ScenarioNote) else "warning"
    print(f"sm-drake: {kind}: {message}", file=sys.stderr)


class StopRequestedError(SmDrakeError):
    """SIGTERM, SIGHUP or Ctrl-C during a run: raised between two steps, so every ``finally`` runs."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class StopOnSignal:
    """Turns SIGTERM, SIGHUP and SIGINT into a request the run honours at its next progress report.

    Raising from the signal handler itself could land inside a callback that
    Drake or a C extension runs and cannot pass an exception through; the
    progress report runs in plain Python between two 0.1 s steps. A second
    signal acts at once (the default handlers are back).
    """

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        for signum in STOP_SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def _handle(self, signum, frame):
        self.signum = signum
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def check(self):
        if self.signum is not None:
            raise StopRequestedError(self.signum)

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        return False


class RaiseOnSignal(StopOnSignal):
    """Raises :class:`StopRequestedError` at once on SIGTERM, SIGHUP or SIGINT: for plain Python
    work (drawing figures) that runs no callback of Drake's, where every ``finally`` can run."""

    def _handle(self, signum, frame):
        super()._handle(signum, frame)
        raise StopRequestedError(signum)


class Progress:
    """A progress bar on simulated time and a quantity (lambda, or time), on stderr.

    On a terminal it redraws one line; otherwise (a log, CI) it prints a line
    at every tenth of the way.
    """

    def __init__(self, lambda_start: float, lambda_end: float, stream=None, label: str = "lambda"):
        self._start, self._end, self._label = lambda_start, lambda_end, label
        self._stream = stream or sys.stderr
        self._live = self._stream.isatty()
        self._next = 0.1
        self._wall = time.perf_counter()

    def __call__(self, t: float, lam: float) -> None:
        span = self._end - self._start
        fraction = min(1.0, max(0.0, (lam - self._start) / span)) if span > 0 else 1.0
        wall = time.perf_counter() - self._wall
        where = f"{self._label} = {lam:5.3f} / {self._end:.3f}"
        text = f"t = {t:6.2f} s  {where}  ({fraction:4.0%})  wall {wall:5.1f} s"
        if self._live:
            filled = int(30 * fraction)
            print(f"\r  [{'#' * filled}{'.' * (30 - filled)}] {text}", end="", file=self._stream, flush=True)
        elif fraction >= self._next - 1e-9:
            print(f"  {text}", file=self._stream, flush=True)
            while fraction >= self._next - 1e-9:
                self._next += 0.1

    def close(self) -> None:
        if self._live:
            print(file=self._stream)
