"""The one base of every exception sm-drake raises on purpose.

``except SmDrakeError`` catches them all; each also derives from the built-in
exception it has always been (``ScenarioError`` a ``ValueError``,
``LogWriteError`` an ``OSError``, ...), so code catching those keeps working.
"""


class SmDrakeError(Exception):
    """An error of sm-drake's own: bad input, a run that cannot go on, a file it cannot write or read."""
