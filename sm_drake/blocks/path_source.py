"""Path source: the motion parameter lambda and the reference p_ref = v(lambda).

Main Loop lines 3-4 of the appendix, eqs. (3) and (40):

    lambda_k = lambda_{k-1} + T lambda_dot_{k-1},    p_ref,k = v(lambda_k),

where lambda_dot_{k-1} is the SAA's output of the previous tick. lambda
stops at lambda_end (the SAA never makes lambda_dot negative); the step
that reaches it reports the rate it actually took, (lambda_end -
lambda_{k-1}) / T, and every tick after it a rate of 0, so p_ref_dot and
p_ref_ddot say the reference has stopped. A tracking diagram ends the run
at that tick (``terminate_at_end``).

===================  ====  =====  ==================================================
port                 size  units  meaning
===================  ====  =====  ==================================================
in  ``lambda_dot``   1     1/s    lambda_dot from the SAA (its previous tick)
out ``lambda``       1     1      lambda_k
out ``lambda_dot``   1     1/s    the rate integrated at this tick
out ``lambda_ddot``  1     1/s^2  its backward difference
out ``p_ref``        3     m      v(lambda_k), eq. (3)
out ``p_ref_dot``    3     m/s    v'(lambda) lambda_dot
out ``p_ref_ddot``   3     m/s^2  v'' lambda_dot^2 + v' lambda_ddot (for bound (22))
out ``signals``      12           all of the above, in this order
===================  ====  =====  ==================================================
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.paths import AsPath, FlowerPath, Path, RasterTrajectory, TrajectoryPath, WaypointsTrajectory
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    Checker,
    CheckWaypointsSource,
    Flower,
    Raster,
    ReadWaypointsFile,
    Waypoints,
)

__all__ = ["AddPathSource", "CheckPathConfig", "FlowerPath", "MakePath", "Path", "PathSource"]


class PathSource(TickSystem):
    """lambda integrator and path v(lambda), Main Loop lines 3-4.

    Args:
        path: the path v(lambda) (``sm_drake.paths``).
        lambda_start: lambda at t = 0 (default: the path's start).
        lambda_end: the last lambda; lambda stops there (default: the path's end).
        period: the algorithm period T, s.
        terminate_at_end: end the simulation at the tick lambda reaches
            lambda_end (the Main Loop's ``while lambda < lambda_end``), through
            the update event's status; off, lambda stays at its end.
    """

    def __init__(
        self,
        path: Path,
        *,
        lambda_start: float | None = None,
        lambda_end: float | None = None,
        period: float = ALGORITHM_PERIOD_S,
        terminate_at_end: bool = False,
    ):
        super().__init__()
        self.terminate_at_end = bool(terminate_at_end)
        lambda_start = path.lambda_start if lambda_start is None else lambda_start
        lambda_end = path.lambda_end if lambda_end is None else lambda_end
        if not lambda_start < lambda_end:
            raise ValueError(f"PathSource: need lambda_start < lambda_end, got {lambda_start}, {lambda_end}")
        self.path = path
        self.period = period
        self.lambda_start = float(lambda_start)
        self.lambda_end = float(lambda_end)
        self._lambda_dot = self.DeclareVectorInputPort("lambda_dot", 1)
        # State: lambda_{k-1} and lambda_dot_{k-2} (for lambda_ddot).
        self._state = self.DeclareDiscreteState(np.array([lambda_start, 0.0]))
        layout = SignalLayout(
            [
                ("lambda", None, "1"),
                ("lambda_dot", None, "1/s"),
                ("lambda_ddot", None, "1/s^2"),
                ("p_ref", 3, "m"),
                ("p_ref_dot", 3, "m/s"),
                ("p_ref_ddot", 3, "m/s^2"),
            ]
        )
        self._DeclareSignals(layout, self._CalcSignals)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _CalcSignals(self, context, s):
        self.CalcSignals(context.get_discrete_state(self._state).value(), self._lambda_dot.Eval(context), s)

    def CalcSignals(self, x, lambda_dot, s) -> None:
        """Tick k's signals into ``s`` from the state ``x`` (lambda_{k-1}, lambda_dot_{k-2}) and the
        SAA's ``lambda_dot`` (its previous tick): the block's arithmetic, without a context."""
        # The layout above, by index: lambda, lambda_dot, lambda_ddot, p_ref, p_ref_dot, p_ref_ddot.
        lambda_prev, lambda_dot_prev = x.tolist()
        lambda_dot = float(lambda_dot[0])
        lam = lambda_prev + self.period * lambda_dot
        if lam > self.lambda_end:  # the last step: the rate it took; after it, none
            lam, lambda_dot = self.lambda_end, (self.lambda_end - lambda_prev) / self.period
        lambda_ddot = (lambda_dot - lambda_dot_prev) / self.period
        v, dv, ddv = self.path.evaluate(lam)
        s[0] = lam
        s[1] = lambda_dot
        s[2] = lambda_ddot
        s[3:6] = v
        s[6:9] = dv * lambda_dot
        s[9:12] = ddv * (lambda_dot * lambda_dot) + dv * lambda_ddot

    def NextState(self, x, s) -> bool:
        """Stores tick k's ``s`` in the state ``x`` for tick k+1; True when lambda reached its end."""
        x[:] = s[0:2]  # lambda, lambda_dot
        return s[0] >= self.lambda_end

    def _Update(self, context, discrete_state):
        ended = self.NextState(discrete_state.get_mutable_value(self._state), self.signals(context))
        if self.terminate_at_end and ended:
            return EventStatus.ReachedTermination(self, "lambda reached lambda_end")
        return EventStatus.Succeeded()


def CheckPathConfig(config: Flower | Waypoints | Raster, where: str = "path") -> None:
    """The fields of the path's kind (the curve itself is checked when it is made: :func:`MakePath`)."""
    c = Checker()
    if isinstance(config, Flower):
        _Coordinates(c, f"{where}.centre", config.centre)
        c.positive(f"{where}.radius", config.radius, "m")
        _Bounded(c, f"{where}.radius", config.radius, MAX_COORDINATE, "m")
        c.number(f"{where}.frequency", config.frequency, "1")
        _Bounded(c, f"{where}.frequency", config.frequency, MAX_FREQUENCY, "1")
        for name in ("lambda_start", "lambda_end"):
            c.number(f"{where}.{name}", getattr(config, name), "1")
            _Bounded(c, f"{where}.{name}", getattr(config, name), MAX_LAMBDA, "1")
        c.number(f"{where}.phase", config.phase, "rad")
        c.require(
            f"{where}.lambda_end",
            config.lambda_end,
            config.lambda_end > config.lambda_start,
            f"> {where}.lambda_start",
        )
    elif isinstance(config, Waypoints):
        CheckWaypointsSource(config, where)
        for i, point in enumerate(config.points):
            _Coordinates(c, f"{where}.points[{i}]", point)
        for i, lam in enumerate(config.lambdas):
            c.number(f"{where}.lambdas[{i}]", lam, "1")
            _Bounded(c, f"{where}.lambdas[{i}]", lam, MAX_LAMBDA, "1")
    elif isinstance(config, Raster):
        for name in ("corner", "edge_u", "edge_v"):
            _Coordinates(c, f"{where}.{name}", getattr(config, name))
        c.positive(f"{where}.spacing", config.spacing, "m")
    else:  # pragma: no cover - the scenario's types are closed
        raise TypeError(f"unknown path kind {config!r}")


# What a path may be: far more than a robot cell, and far from where double precision gives out.
MAX_COORDINATE = 1e3  # m, |x|, |y|, |z| of a point, a radius, an edge
MAX_LAMBDA = 1e9  # |lambda| of a range or a waypoint
MAX_FREQUENCY = 1e3  # the flower's k


def _Coordinates(c: Checker, path: str, value) -> None:
    c.vector(path, value, 3, "m")
    c.require(
        path,
        value,
        max(abs(float(x)) for x in value) <= MAX_COORDINATE,
        f"coordinates within +-{MAX_COORDINATE:g} m",
    )


def _Bounded(c: Checker, path: str, value, limit: float, unit: str) -> None:
    c.require(path, value, abs(float(value)) <= limit, f"a number within +-{limit:g} ({unit})")


def MakePath(config: Flower | Waypoints | Raster, where: str = "path") -> Path:
    """The path the scenario's ``path`` section describes, checked (:func:`sm_drake.paths.CheckPath`).

    Raises:
        ScenarioError: a field is wrong or the curve breaks a rule; the message names the field.
    """
    CheckPathConfig(config, where)
    if isinstance(config, Flower):
        path = FlowerPath(
            config.centre,
            config.radius,
            config.frequency,
            config.phase,
            lambda_start=config.lambda_start,
            lambda_end=config.lambda_end,
        )
    elif isinstance(config, Waypoints):
        points, lambdas = (config.points, config.lambdas)
        if config.file:
            points, lambdas = ReadWaypointsFile(config.file, f"{where}.file")
        path = TrajectoryPath(WaypointsTrajectory(points, lambdas, where), where=where, require_c2=False)
    else:
        trajectory = RasterTrajectory(config.corner, config.edge_u, config.edge_v, config.spacing, where)
        path = TrajectoryPath(trajectory, where=where, require_c2=False)
    return AsPath(path, where)


def AddPathSource(
    builder,
    config: Flower | Waypoints | Raster,
    *,
    period: float = ALGORITHM_PERIOD_S,
    path: Path | None = None,
    where: str = "path",
    name: str = "path_source",
):
    """Adds the path source of the path ``config`` describes, checked, named ``name``.

    ``path``: a path of your own instead (any object with the methods of
    ``sm_drake.paths.Path``, or a Drake ``Trajectory``), with its own lambda
    range; ``config`` is then not read. It ends the simulation at the tick
    lambda reaches its end (``terminate_at_end``).

    Raises:
        ScenarioError: a field of ``config`` is wrong, or the path breaks a rule; the message names it.
    """
    path = MakePath(config, where) if path is None else AsPath(path, where)
    source = PathSource(path, period=period, terminate_at_end=True)
    return builder.AddNamedSystem(name, source)
