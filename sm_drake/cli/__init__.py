"""The ``sm-drake`` command's entry point.

It imports nothing heavy itself: the command (``sm_drake.cli.commands``) and
Drake load inside ``main``, with Ctrl-C and SIGTERM held off until they have
loaded (an interrupt raised inside a compiled module's import comes out as
some other error, with a traceback); then the command stops with one line
and exit 130 or 143, before anything runs.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    received: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)

    def hold(signum, frame):
        received.append(signum)

    previous = {signum: signal.signal(signum, hold) for signum in held}
    try:
        from sm_drake.cli.commands import main as command
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if received:
        word, code = ("terminated", 143) if received[0] == signal.SIGTERM else ("interrupted", 130)
        print(f"\nsm-drake: {word} while starting; nothing was run", file=sys.stderr)
        return code
    return command(argv)
