"""Names of the systems a scheme adds, so that several schemes can share one ``DiagramBuilder``.

Drake requires every system of a diagram to have a name of its own. A scheme
(``sm_drake.diagram.AddTrackingControl``) names its systems after their roles
(``path_source``, ``plant``, ``redundancy_resolution_signals``...); with a
``prefix`` such as ``"left/"`` they become ``left/path_source``, ``left/plant``...
The default prefix, ``""``, keeps the names as they are.
"""

from __future__ import annotations

import re

# One or more segments of letters, digits, '_' and '-', each closed by '/': "left/", "cell_1/arm-a/".
# No ':' (Drake's system paths are joined with "::"), no spaces, no empty segment, no leading '/'.
_PREFIX = re.compile(r"(?:[A-Za-z0-9_-]+/)+")


def CheckPrefix(prefix: str) -> str:
    """Returns ``prefix`` if it is a valid prefix of system names: ``""``, or names of letters, digits,
    ``_`` and ``-``, each followed by ``/`` (``"left/"``, ``"cell_1/arm/"``).

    Raises:
        ValueError: any other prefix, in one line that says what is expected.
    """
    if not isinstance(prefix, str):
        raise ValueError(f"prefix {prefix!r}: expected a string such as 'left/'")
    if prefix and not _PREFIX.fullmatch(prefix):
        hint = f" (did you mean {prefix + '/'!r}?)" if _PREFIX.fullmatch(prefix + "/") else ""
        raise ValueError(
            f"prefix {prefix!r}: expected '' or names of letters, digits, '_' or '-', each followed "
            f"by '/', such as 'left/' or 'cell_1/arm/'{hint}"
        )
    return prefix
