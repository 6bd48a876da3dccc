"""The ``Checker`` toolkit: the rules a configuration's fields are held to, each in one line.

A block checks its arguments in its constructor with ``Checker(owner)``: a bad
one raises :class:`ArgumentError`, ``PathConditioning: amplitude = -1.0:
expected a finite number > 0 (m)``. Where a scenario's section is applied to a
block (``Add<Block>``), :func:`FieldPaths` names the field as the scenario
does instead: ``path_conditioning.amplitude = -1.0: expected a finite number >
0 (m)``, the same rule and text. The sections no block owns are checked in
:mod:`sm_drake.scenario.rules` with ``Checker()``, which names full field
paths. Every rule raises a :class:`~sm_drake.scenario.config.ScenarioError` in
one line.
"""

from __future__ import annotations

import contextlib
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


class ArgumentError(ScenarioError):
    """A bad argument of a block or a constraint, ``<owner>: <field> = <value>: expected <...>``.

    ``field`` is the argument's name (with an index, ``qdot_max[1]``), ``rest`` the text after it;
    :func:`FieldPaths` turns it into the scenario's field. ``refers``: the other arguments the
    expectation names (``{period}`` in ``rest``), named as fields by :func:`FieldPaths` too.
    """

    def __init__(self, owner: str, field: str, rest: str, refers: tuple[str, ...] = ()):
        super().__init__(f"{owner}: {field}{rest.format(**{name: name for name in refers})}")
        self.owner, self.field, self.rest, self.refers = owner, field, rest, refers


@contextlib.contextmanager
def FieldPaths(where: str, **fields: str):
    """Inside, an :class:`ArgumentError` names the scenario's field instead of the argument.

    The argument ``x`` is the field ``<where>.x``, or ``fields["x"]`` where a
    section names it otherwise (``p_dot_max="limits.p_dot_max"``); an index
    stays (``qdot_max[1]``: ``limits.qdot_max[1]``), unless ``fields`` names
    the element itself (``**{"noise_std[0]": "perturbation.sensor_noise_q"}``).
    The rule's text is the block's own.
    """
    try:
        yield
    except ArgumentError as error:
        rest = error.rest.format(**{name: fields.get(name, f"{where}.{name}") for name in error.refers})
        if error.field in fields:  # an element a section names on its own (noise_std[0])
            raise ScenarioError(f"{fields[error.field]}{rest}") from None
        name = re.match(r"\w*", error.field).group()
        path = fields.get(name, f"{where}.{name}")
        raise ScenarioError(f"{path}{error.field[len(name) :]}{rest}") from None


def _listed(value):
    """A tuple or 1-d array as a list and a NumPy number as Python's (as a scenario holds them)."""
    if isinstance(value, tuple):
        return list(value)
    if getattr(value, "ndim", None) in (0, 1) and hasattr(value, "tolist"):
        return value.tolist()
    return value


class Checker:
    """The rules a configuration's fields are held to; each raises :class:`ScenarioError` in one line.

    Without ``owner``, ``path`` names the field as a scenario names it
    (``simulation.duration_max``). With ``owner`` (a block's or constraint's
    class), ``path`` is its argument's name and a bad one raises
    :class:`ArgumentError` (``Add<Block>`` names the field with :func:`FieldPaths`).
    """

    def __init__(self, owner: str | None = None):
        self.owner = owner

    def require(self, path: str, value, ok: bool, expected: str, refers: tuple[str, ...] = ()) -> None:
        """The rule: ``ok``, else ``<path> = <value>: expected <expected>``. With an owner,
        ``expected`` may name other arguments as ``{name}`` (listed in ``refers``)."""
        if not ok:  # a value shown in full would make no one line of a 2-million-element list
            shown = _SHORT.repr(_listed(value))
            if self.owner is None:
                raise ScenarioError(f"{path} = {shown}: expected {expected.format(**{n: n for n in refers})}")
            shown = shown.replace("{", "{{").replace("}", "}}")  # the text is formatted with the names
            expected = expected if refers else expected.replace("{", "{{").replace("}", "}}")
            raise ArgumentError(self.owner, path, f" = {shown}: expected {expected}", refers)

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
        """A list of ``size`` finite numbers (any size: None); a tuple or a 1-d array will do."""
        value = _listed(value)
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

    def multiple(self, path: str, value, period: float, what: str, refers: tuple[str, ...] = ()) -> None:
        """A whole multiple (>= 1) of ``period``, named ``what`` (:func:`ticks_per_sample`'s rule;
        ``what`` may be another argument, ``"{period}"`` with ``refers=("period",)``)."""
        self.positive(path, value, "s")
        try:
            ticks_per_sample(float(value), period)
        except (ValueError, OverflowError):
            self.require(path, value, False, f"a whole multiple of {what} = {period} s", refers)
