"""The exit codes of the ``sm-drake`` command, each defined here once.

The README's table explains them; the tests and ``tools/hostile_pass.py`` read
:data:`EXIT_CODES` from here to hold every invocation to them.
"""

import signal

EXIT_OK = 0  # done: the run completed within its limits, the plan passed its check
EXIT_INCOMPLETE = 1  # the run ended before lambda reached its end
EXIT_USAGE = 2  # bad input: nothing was run
EXIT_FAULT = 3  # a fault stopped the run (a non-finite value, the integrator giving up); its log is valid
EXIT_TRAPPED = 4  # lambda stood still with constraints active (Section 6's trap); its log is valid
EXIT_PLAN_FAILED = 5  # sm-drake plan: the plan was written but failed its check
EXIT_OUTSIDE_LIMITS = 6  # the task completed with a constraint or speed limit outside its band; log valid
EXIT_IO = 74  # stdout or an output could not be written (a closed pipe, a full disk): sysexits' EX_IOERR
EXIT_HANGUP = 129  # SIGHUP (its terminal closed): 128 + 1, handled as SIGTERM
EXIT_INTERRUPTED = 130  # Ctrl-C (SIGINT): 128 + 2, as a shell reports it
EXIT_TERMINATED = 143  # SIGTERM: 128 + 15

EXIT_CODES = frozenset(
    (
        EXIT_OK,
        EXIT_INCOMPLETE,
        EXIT_USAGE,
        EXIT_FAULT,
        EXIT_TRAPPED,
        EXIT_PLAN_FAILED,
        EXIT_OUTSIDE_LIMITS,
        EXIT_IO,
        EXIT_HANGUP,
        EXIT_INTERRUPTED,
        EXIT_TERMINATED,
    )
)

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)  # each stops a command as Ctrl-C does


def SignalExit(signum: int) -> tuple[str, int]:
    """What a stop by ``signum`` (one of :data:`STOP_SIGNALS`) is called, and its exit code."""
    if signum == signal.SIGTERM:
        return "terminated", EXIT_TERMINATED
    if signum == signal.SIGHUP:
        return "hung up (SIGHUP)", EXIT_HANGUP
    return "interrupted", EXIT_INTERRUPTED
