"""Paths v(lambda) for the path source: the flower (40), waypoints, a spray raster, any Drake Trajectory.

A path is any object with the methods of :class:`Path`: its lambda range and
``evaluate(lambda) -> (v, v', v'')``. The SAA and the PCA's bound (22) use
v'' (through p_ref_ddot), so a path must be twice continuously
differentiable (C2). Every kind here is:

- :class:`FlowerPath`, eq. (40), the paper's;
- :func:`WaypointsTrajectory`, points joined by Drake's C2 cubic spline, with
  lambda the chord length (m) unless given;
- :func:`RasterTrajectory`, strokes over a rectangle of any orientation
  joined by quintic turns;
- :class:`TrajectoryPath`, the one adapter of a Drake ``Trajectory``
  (``PiecewisePolynomial``, ``BsplineTrajectory``, ...) to a path, which
  refuses one that is not C2 (a polyline).

:func:`AsPath` turns what a user passes (a path or a Trajectory) into a path;
:func:`CheckPath` holds any path to the rules every run needs.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import BsplineTrajectory, PiecewisePolynomial, Trajectory

from sm_drake.scenario import ScenarioError

MAX_WAYPOINTS = 10_000  # points of one path: a 1 mm spacing over 10 m
_CONTINUITY_TOLERANCE = 1e-6  # of the largest |v^(k)|, at the breaks of a piecewise polynomial


@runtime_checkable
class Path(Protocol):
    """A twice continuously differentiable path v(lambda) in the workspace, m."""

    lambda_start: float  # lambda at the path's start
    lambda_end: float  # lambda at its end, > lambda_start

    def evaluate(self, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v, dv/dlambda, d2v/dlambda2), each (3,), m."""
        ...


class FlowerPath:
    """The eight-petal flower of eq. (40), in a plane x = const.

    v(lambda) = centre + radius sin(k lambda) [0, cos(lambda - phase), sin(lambda - phase)]

    with k = 4 and phase = pi/8 in the paper (centre [0.7818, -0.1501, 0.0266] m,
    radius 0.255 m), lambda in [0, 2 pi].
    """

    def __init__(
        self,
        centre=(0.7818, -0.1501, 0.0266),
        radius=0.255,
        frequency=4.0,
        phase=math.pi / 8,
        *,
        lambda_start: float = 0.0,
        lambda_end: float = 2 * math.pi,
    ):
        self.centre = np.asarray(centre, dtype=float)
        self.radius = float(radius)
        self.frequency = float(frequency)
        self.phase = float(phase)
        self.lambda_start = float(lambda_start)
        self.lambda_end = float(lambda_end)
        if self.centre.shape != (3,) or not np.all(np.isfinite(self.centre)):
            raise ValueError(f"FlowerPath: centre must be a finite 3-vector, got {centre}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"FlowerPath: radius must be finite and > 0 m, got {radius}")
        self._centre = tuple(self.centre.tolist())

    def evaluate(self, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k, r = self.frequency, self.radius
        angle = lam - self.phase
        c, s = math.cos(angle), math.sin(angle)
        sk, ck = math.sin(k * lam), math.cos(k * lam)
        # u = [0, cos, sin], u' = [0, -sin, cos], u'' = -u; scalar arithmetic, one array.
        x, y, z = self._centre
        a, b = (k * k + 1) * sk, 2 * k * ck
        rows = np.array(
            [
                [x, y + r * sk * c, z + r * sk * s],
                [0.0, r * (k * ck * c - sk * s), r * (k * ck * s + sk * c)],
                [0.0, r * (-a * c - b * s), r * (-a * s + b * c)],
            ]
        )
        return rows[0], rows[1], rows[2]


class TrajectoryPath:
    """A Drake ``Trajectory`` of a 3-vector as a path: lambda is the trajectory's time.

    Args:
        trajectory: 3 x 1 (or 1 x 3) values, at least C2 over its range: a
            ``PiecewisePolynomial`` is checked at every break, a
            ``BsplineTrajectory`` by its order and knots.
        lambda_start, lambda_end: the part to follow (default: all of it),
            inside the trajectory's range.
        where: how errors name the path.
        require_c2: check that it is C2 (off for the curves this module makes,
            C2 by construction: ``tests/test_paths.py`` holds them to it).

    Raises:
        ScenarioError: not a 3-vector, no derivatives, not C2, or the range outside the trajectory.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        *,
        lambda_start: float | None = None,
        lambda_end: float | None = None,
        where: str = "path",
        require_c2: bool = True,
    ):
        if trajectory.rows() * trajectory.cols() != 3:
            raise ScenarioError(
                f"{where}: a trajectory of {trajectory.rows()} x {trajectory.cols()} values; "
                "expected a 3-vector (m)"
            )
        if not trajectory.has_derivative():
            raise ScenarioError(f"{where}: the trajectory has no derivatives; expected a C2 curve")
        t0, t1 = trajectory.start_time(), trajectory.end_time()
        self.lambda_start = float(t0 if lambda_start is None else lambda_start)
        self.lambda_end = float(t1 if lambda_end is None else lambda_end)
        if not t0 <= self.lambda_start < self.lambda_end <= t1:
            raise ScenarioError(
                f"{where}: lambda in [{self.lambda_start:g}, {self.lambda_end:g}]; expected a range "
                f"inside the trajectory's [{t0:g}, {t1:g}]"
            )
        if require_c2:
            _RequireC2(trajectory, where)
        self.trajectory = trajectory
        self._v = trajectory
        self._dv = trajectory.MakeDerivative(1)
        self._ddv = trajectory.MakeDerivative(2)

    def evaluate(self, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._v.value(lam).ravel(), self._dv.value(lam).ravel(), self._ddv.value(lam).ravel()


def AsPath(path, where: str = "path") -> Path:
    """``path`` as a path: a Drake ``Trajectory`` through :class:`TrajectoryPath`, a path as it is.

    Raises:
        TypeError: neither a Trajectory nor an object with ``evaluate``, ``lambda_start``, ``lambda_end``.
        ScenarioError: the path breaks a rule of :func:`CheckPath`.
    """
    if isinstance(path, Trajectory):
        path = TrajectoryPath(path, where=where)
    elif not isinstance(path, Path):
        raise TypeError(
            f"{where}: {type(path).__name__} is not a path: expected a Drake Trajectory or an object with "
            "lambda_start, lambda_end and evaluate(lambda) -> (v, v', v'')"
        )
    CheckPath(path, where, derivatives=not isinstance(path, FlowerPath | TrajectoryPath))
    return path


def CheckPath(path: Path, where: str = "path", samples: int = 257, *, derivatives: bool = True) -> None:
    """The rules every path is held to, on ``samples`` values of lambda over its range.

    Its range finite and increasing; v, v' and v'' finite 3-vectors; with
    ``derivatives``, v' the derivative of v and v'' that of v' (differences
    of second order, to 0.1 % of their largest value): what a path of one's
    own gets wrong first. (:func:`AsPath` leaves that out for the flower and
    Drake's trajectories, whose derivatives are exact: at lambda ~ 1e7 the
    differences themselves would be off by more.)

    Raises:
        ScenarioError: one line naming ``where``, the lambda and what was expected.
    """
    start, end = path.lambda_start, path.lambda_end
    if not (math.isfinite(start) and math.isfinite(end) and start < end):
        raise ScenarioError(f"{where}: lambda in [{start}, {end}]; expected finite lambda_start < lambda_end")
    lams = np.linspace(start, end, samples)
    values = []
    for lam in lams:
        triple = path.evaluate(float(lam))
        arrays = [np.asarray(x, dtype=float) for x in triple]
        if len(arrays) != 3 or any(a.shape != (3,) for a in arrays):
            raise ScenarioError(f"{where}: evaluate({lam:g}) gave no (v, v', v''), each a 3-vector (m)")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ScenarioError(
                f"{where}: a non-finite value at lambda = {lam:g}; expected finite v, v', v''"
            )
        values.append(arrays)
    if not derivatives:
        return
    h = 1e-6 * min(end - start, 1.0)  # small against the range and against any path's own scale
    for order, name, of in ((1, "v'", "v"), (2, "v''", "v'")):
        scale = max(float(np.linalg.norm(v[order])) for v in values) + 1e-9
        for lam, v in zip(lams, values, strict=True):
            difference = _Derivative(path, order - 1, float(lam), h)
            if np.linalg.norm(difference - v[order]) > 1e-3 * scale:
                raise ScenarioError(
                    f"{where}: {name} at lambda = {lam:g} is not the derivative of {of}; "
                    "expected evaluate() to give (v, dv/dlambda, d2v/dlambda2)"
                )


def _Derivative(path: Path, k: int, x: float, h: float) -> np.ndarray:
    """d/dlambda of the k-th of (v, v', v'') at x, to second order in h, from values inside the path's
    range only (one-sided at its ends)."""

    def f(lam: float) -> np.ndarray:
        return path.evaluate(lam)[k]

    if x - h < path.lambda_start:
        return (-3 * np.asarray(f(x)) + 4 * np.asarray(f(x + h)) - np.asarray(f(x + 2 * h))) / (2 * h)
    if x + h > path.lambda_end:
        return (3 * np.asarray(f(x)) - 4 * np.asarray(f(x - h)) + np.asarray(f(x - 2 * h))) / (2 * h)
    return (np.asarray(f(x + h)) - np.asarray(f(x - h))) / (2 * h)


def PathSamples(
    path: Path, lambda_start: float | None = None, lambda_end: float | None = None, count: int = 600
) -> tuple[np.ndarray, np.ndarray]:
    """(lambdas (count,), points (count, 3), m): v(lambda) at ``count`` even steps over
    [lambda_start, lambda_end] (default: the path's range), for drawing and checking it."""
    start = path.lambda_start if lambda_start is None else lambda_start
    end = path.lambda_end if lambda_end is None else lambda_end
    lams = np.linspace(start, end, count)
    return lams, np.array([path.evaluate(lam)[0] for lam in lams])


def PathCentre(path: Path, points: np.ndarray) -> np.ndarray:
    """Where to draw the workspace planes: the flower's centre, else the middle of ``points``, m."""
    if isinstance(path, FlowerPath):
        return path.centre
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def WaypointsTrajectory(points, lambdas=None, where: str = "path") -> PiecewisePolynomial:
    """The C2 cubic spline through ``points`` (N x 3, m), Drake's ``CubicWithContinuousSecondDerivatives``.

    lambda at each point is ``lambdas`` (strictly increasing) or, by default,
    the chord length from the first point (m): then |v'| is about 1 and the
    SAA's lambda_dot_d is the tcp's desired speed, m/s. Two points give the
    segment between them.

    Raises:
        ScenarioError: too few or too many points, repeated points, a bad lambda.
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or not 2 <= len(P) <= MAX_WAYPOINTS:
        raise ScenarioError(
            f"{where}.points: {P.shape[0] if P.ndim else 0} points; expected 2 to {MAX_WAYPOINTS} "
            "points of 3 coordinates each (m)"
        )
    if not np.all(np.isfinite(P)):
        i = int(np.flatnonzero(~np.all(np.isfinite(P), axis=1))[0])
        raise ScenarioError(f"{where}.points[{i}] = {P[i].tolist()}: expected finite coordinates (m)")
    chords = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if lambdas is None or len(lambdas) == 0:
        if np.any(chords <= 1e-9):
            i = int(np.flatnonzero(chords <= 1e-9)[0]) + 1
            raise ScenarioError(
                f"{where}.points[{i}] repeats points[{i - 1}]; expected distinct consecutive points"
            )
        breaks = np.concatenate([[0.0], np.cumsum(chords)])
    else:
        breaks = np.asarray(lambdas, dtype=float)
        if breaks.shape != (len(P),) or not np.all(np.isfinite(breaks)) or np.any(np.diff(breaks) <= 0):
            raise ScenarioError(
                f"{where}.lambdas: expected {len(P)} finite values, one per point, strictly increasing"
            )
    if len(P) == 2:
        return PiecewisePolynomial.FirstOrderHold(breaks, P.T)  # a straight segment: v'' = 0 is C2
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(breaks, P.T, False)


def RasterTrajectory(corner, edge_u, edge_v, spacing: float, where: str = "path") -> PiecewisePolynomial:
    """A spray raster over the rectangle ``corner + a edge_u + b edge_v``, a, b in [0, 1] (m).

    Strokes run along ``edge_u`` (alternating in direction), one every
    ``spacing`` along ``edge_v`` from the corner on; a quintic turns from
    each stroke's end to the next one's start outside the rectangle, with
    the strokes' velocity and zero acceleration at both ends, so the path is
    C2. lambda is the length along the strokes and, on a turn of parameter
    length L = 1.6 spacing (about a half circle's pi/2 spacing; the turn
    reaches 0.5 spacing beyond the rectangle), |v'| stays within [0.92, 1.18].

    Raises:
        ScenarioError: a zero or non-finite edge, edges not perpendicular, a bad spacing.
    """
    c, U, V = (np.asarray(x, dtype=float) for x in (corner, edge_u, edge_v))
    width, height = float(np.linalg.norm(U)), float(np.linalg.norm(V))
    for name, x in (("corner", c), ("edge_u", U), ("edge_v", V)):
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ScenarioError(f"{where}.{name} = {x.tolist()}: expected 3 finite coordinates (m)")
    for name, length in (("edge_u", width), ("edge_v", height)):
        if length < 1e-6:
            raise ScenarioError(f"{where}.{name}: expected a non-zero edge (at least 1 um)")
    if abs(U @ V) > 1e-6 * width * height:
        raise ScenarioError(f"{where}.edge_v: expected it perpendicular to edge_u (a rectangle)")
    s = float(spacing)
    if not (math.isfinite(s) and s > 0 and s <= height):
        raise ScenarioError(
            f"{where}.spacing = {spacing}: expected a number in (0, |edge_v| = {height:g}] (m)"
        )
    strokes = math.floor(height / s + 1e-3) + 1  # as many as fit, to 0.1 % of a spacing
    if 2 * strokes - 1 > MAX_WAYPOINTS:
        raise ScenarioError(
            f"{where}.spacing = {spacing}: {strokes} strokes; expected at most {MAX_WAYPOINTS // 2}"
        )
    u, v = U / width, V / height
    L = 1.6 * s
    segments, breaks = [], [0.0]
    for k in range(strokes):
        d = u if k % 2 == 0 else -u
        start = c + k * s * v + (0 if k % 2 == 0 else 1) * U
        segments.append([start, d])  # p(t) = start + d t, t in [0, width]
        breaks.append(breaks[-1] + width)
        if k + 1 < strokes:
            end = start + width * d
            # p(t) = end + d L (tau - 2 tau^3 + tau^4) + s v (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / L
            w = s * v
            segments.append(
                [end, d, np.zeros(3), (-2 * L * d + 10 * w) / L**3, (L * d - 15 * w) / L**4, 6 * w / L**5]
            )
            breaks.append(breaks[-1] + L)
    matrices = [
        np.array([[Polynomial(np.array([coefficients[i] for coefficients in segment]))] for i in range(3)])
        for segment in segments
    ]
    return PiecewisePolynomial(matrices, breaks)


def _RequireC2(trajectory: Trajectory, where: str) -> None:
    """A PiecewisePolynomial's value, v' and v'' equal on both sides of every break; a B-spline of
    order 4 or more whose knots repeat at most order - 3 times. Other trajectories are taken as given."""
    if isinstance(trajectory, PiecewisePolynomial):
        _RequireC2Breaks(trajectory, where)
    elif isinstance(trajectory, BsplineTrajectory):
        order = trajectory.basis().order()
        knots = np.asarray(trajectory.basis().knots())
        interior = knots[order:-order] if len(knots) > 2 * order else np.array([])
        _, counts = np.unique(interior, return_counts=True)
        if order < 4 or (counts.size and counts.max() > order - 3):
            raise ScenarioError(
                f"{where}: a B-spline of order {order}"
                + (" with repeated knots" if order >= 4 else "")
                + " is not C2; expected order >= 4 (cubic) with simple interior knots"
            )


def _RequireC2Breaks(pp: PiecewisePolynomial, where: str) -> None:
    times = pp.get_segment_times()
    n = pp.get_number_of_segments()
    coefficients = []  # per segment, (rows, degree + 1) in local time
    for i in range(n):
        cells = [(r, 0) for r in range(pp.rows())] if pp.cols() == 1 else [(0, c) for c in range(pp.cols())]
        rows = [np.asarray(pp.getPolynomial(i, r, c).GetCoefficients(), dtype=float) for r, c in cells]
        degree = max(len(r) for r in rows)
        coefficients.append(np.array([np.pad(r, (0, degree - len(r))) for r in rows]))

    def derivative(C: np.ndarray, order: int, t: float) -> np.ndarray:
        powers = np.arange(C.shape[1])
        factor = np.ones(C.shape[1])
        for k in range(order):
            factor = factor * np.maximum(powers - k, 0)
        exponents = np.maximum(powers - order, 0)
        return (C * factor) @ (t**exponents)

    for order, name in ((0, "v"), (1, "v'"), (2, "v''")):
        left = [derivative(coefficients[i], order, times[i + 1] - times[i]) for i in range(n - 1)]
        right = [derivative(coefficients[i + 1], order, 0.0) for i in range(n - 1)]
        scale = max([float(np.linalg.norm(x)) for x in left + right] + [1.0]) if order else 1.0
        for i, (a, b) in enumerate(zip(left, right, strict=True)):
            if np.linalg.norm(a - b) > _CONTINUITY_TOLERANCE * scale:
                hint = (
                    "a polyline has corners: blend them (Drake's "
                    "PiecewisePolynomial.CubicWithContinuousSecondDerivatives through the points, or a "
                    "B-spline), or give the points as !Waypoints"
                )
                raise ScenarioError(
                    f"{where}: {name} jumps at lambda = {times[i + 1]:g}; expected a C2 curve ({hint})"
                )
