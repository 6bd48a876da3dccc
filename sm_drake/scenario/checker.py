"""The ``Checker`` toolkit: the rules a configuration's fields are held to, each in one line.

Every ``Check*Config`` function (beside each block, and in
:mod:`sm_drake.scenario.rules` for the scenario's own sections) is written with
it; each rule raises :class:`~sm_drake.scenario.config.ScenarioError` naming the
field as a scenario names it and what it expects.
"""

from __future__ import annotations

import math
import re
import reprlib

from sm_drake.scenario.config import ScenarioError, ticks_per_sample

MAX_VECTOR = 1000  # values in one list of numbers (q0, qdot0, qdot_max, ...)
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")  # a scenario or constraint name: also a file name
_NAME_EXPECTED = (
    "letters, digits, '_', '.' or '-' (at most 100, no path separator), starting with a letter or digit"
)


def _finite(value) -> bool:
    try:
        return bool(math.isfinite(float(value)))
    except (TypeError, ValueError):
        return False


_SHORT = reprlib.Repr()
_SHORT.maxlist, _SHORT.maxstring, _SHORT.maxother = 8, 60, 60


class Checker:
    """The rules a configuration's fields are held to; each raises :class:`ScenarioError` in one line.

    ``path`` names the field as a scenario names it (``speed_auto_regulation.alpha``);
    the ``Check*Config`` functions beside each block take the prefix as ``where``.
    """

    def require(self, path: str, value, ok: bool, expected: str) -> None:
        if not ok:  # a value shown in full would make no one line of a 2-million-element list
            raise ScenarioError(f"{path} = {_SHORT.repr(value)}: expected {expected}")

    def positive(self, path: str, value, unit: str) -> None:
        self.require(path, value, _finite(value) and float(value) > 0, f"a finite number > 0 ({unit})")

    @staticmethod
    def finite(value) -> bool:
        """Whether ``value`` is a finite number (anything else, None or a text, is not)."""
        return _finite(value)

    def number(self, path: str, value, unit: str) -> None:
        self.require(path, value, _finite(value), f"a finite number ({unit})")

    def at_least(self, path: str, value, low: float, expected: str) -> None:
        self.require(path, value, _finite(value) and float(value) >= low, expected)

    def fraction(self, path: str, value, expected: str = "a fraction in [0, 1) of the limit") -> None:
        self.require(path, value, _finite(value) and 0 <= float(value) < 1, expected)

    def vector(self, path: str, value, size: int | None, unit: str, nonzero: bool = False) -> None:
        if isinstance(value, list) and len(value) > MAX_VECTOR:
            self.require(path, value, False, f"at most {MAX_VECTOR} values, not {len(value)}")
        ok = isinstance(value, list) and (size is None or len(value) == size) and len(value) > 0
        ok = ok and all(_finite(x) for x in value)
        if ok and nonzero:
            ok = any(float(x) != 0 for x in value)
        size_text = f"{size} " if size else ""
        what = "non-zero " if nonzero else ""
        self.require(path, value, ok, f"a {what}list of {size_text}finite numbers ({unit})")

    def name(self, path: str, value) -> None:
        self.require(path, value, bool(_NAME.fullmatch(str(value))), _NAME_EXPECTED)

    def bound_factor(self, path: str, value) -> None:
        ok = _finite(value) and (float(value) == 0 or float(value) >= 1)
        self.require(path, value, ok, "0 (the fixed amplitude) or a factor >= 1 on the lower bound")

    def cut_off(self, path: str, alpha, period: float) -> None:
        """Section 6: T << pi/alpha; required here as alpha T <= 0.1 pi."""
        self.positive(path, alpha, "rad/s")
        self.require(
            path,
            alpha,
            float(alpha) * period <= 0.1 * math.pi,
            f"alpha T << pi (at most {0.1 * math.pi / period:.4g} rad/s)",
        )

    def multiple(self, path: str, value, period: float, what: str) -> None:
        """A whole multiple (>= 1) of ``period``, named ``what`` (:func:`ticks_per_sample`'s rule)."""
        self.positive(path, value, "s")
        try:
            ticks_per_sample(float(value), period)
        except (ValueError, OverflowError):
            self.require(path, value, False, f"a whole multiple of {what} = {period} s")
