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

import signal
import sys
from collections.abc import Sequence

from sm_drake.cli.exits import STOP_SIGNALS, SignalExit


def main(argv: Sequence[str] | None = None) -> int:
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
