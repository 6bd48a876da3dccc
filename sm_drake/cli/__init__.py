"""The ``sm-drake`` command line; :func:`main` is its entry point (the console script's and
``python -m sm_drake``'s).

Its parts: the parser and its argument types (``parser``, ``live_options``), the
subcommands and the exit code each way they end gives (``commands``), the
terminal (``terminal``: the guarded standard output, signals, progress),
``sm-drake model``'s summary (``model_summary``) and the exit codes
(``exits``).

The entry point imports nothing heavy itself: the command (:mod:`sm_drake.cli.commands`)
and Drake load inside ``main``, with Ctrl-C, SIGTERM and SIGHUP held off until they have
loaded (an interrupt raised inside a compiled module's import comes out as
some other error, with a traceback); then the command stops with one line
and exit 130, 143 or 129, before anything runs.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
from collections.abc import Sequence

from sm_drake.cli.exits import STOP_SIGNALS, SignalExit


class _ClosedStdout:
    """The standard output of a command started with it closed: every write an EBADF error."""

    encoding = "utf-8"

    def write(self, text):
        raise OSError(errno.EBADF, "the standard output is closed")

    def flush(self):
        pass

    def isatty(self):
        return False

    def fileno(self):
        return 1


def _StandardStreams() -> None:
    """The standard streams made safe before anything opens a file.

    A stream closed at start gets ``/dev/null`` on its descriptor, so that no
    file the command opens (the log) takes descriptor 0, 1 or 2 and
    receives the command's messages; a closed stdin reads nothing, a closed
    stderr takes the messages nowhere, a closed stdout is an I/O error at
    the first write (exit 74, the files whole). Text that the stream's
    encoding cannot hold (a non-ASCII path on an ASCII terminal) is written
    escaped.
    """
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            os.open(os.devnull, os.O_RDWR)  # the lowest free descriptor: this one
            name = ("stdin", "stdout", "stderr")[fd]
            if fd == 1:
                sys.stdout = _ClosedStdout()
            else:
                setattr(sys, name, open(fd, "r" if fd == 0 else "w", closefd=False))  # noqa: SIM115 (for the process)
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def main(argv: Sequence[str] | None = None) -> int:
    _StandardStreams()
    received: list[int] = []

    def hold(signum, frame):
        received.append(signum)

    previous = {signum: signal.signal(signum, hold) for signum in STOP_SIGNALS}
    try:
        from sm_drake.cli.commands import Execute
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if received:
        word, code = SignalExit(received[0])
        print(f"\nsm-drake: {word} while starting; nothing was run", file=sys.stderr)
        return code
    return Execute(argv)
