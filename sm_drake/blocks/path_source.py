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

import math
from typing import Protocol

import numpy as np
from pydrake.systems.framework import EventStatus

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.scenario import ALGORITHM_PERIOD_S, Checker, PathConfig


class Path(Protocol):
    """A twice-differentiable path v(lambda) in the workspace."""

    def evaluate(self, lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v, dv/dlambda, d2v/dlambda2), each (3,), m."""
        ...


class FlowerPath:
    """The eight-petal flower of eq. (40), in a plane x = const.

    v(lambda) = centre + radius sin(k lambda) [0, cos(lambda - phase), sin(lambda - phase)]

    with k = 4 and phase = pi/8 in the paper (centre [0.7818, -0.1501, 0.0266] m,
    radius 0.255 m).
    """

    def __init__(self, centre=(0.7818, -0.1501, 0.0266), radius=0.255, frequency=4.0, phase=math.pi / 8):
        self.centre = np.asarray(centre, dtype=float)
        self.radius = float(radius)
        self.frequency = float(frequency)
        self.phase = float(phase)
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


class PathSource(TickSystem):
    """lambda integrator and path v(lambda), Main Loop lines 3-4.

    Args:
        path: the path v(lambda).
        lambda_start: lambda at t = 0.
        lambda_end: the last lambda; lambda stops there.
        period: the algorithm period T, s.
        terminate_at_end: end the simulation at the tick lambda reaches
            lambda_end (the Main Loop's ``while lambda < lambda_end``), through
            the update event's status; off, lambda stays at its end.
    """

    def __init__(
        self,
        path: Path,
        *,
        lambda_start: float = 0.0,
        lambda_end: float = 2 * math.pi,
        period: float = ALGORITHM_PERIOD_S,
        terminate_at_end: bool = False,
    ):
        super().__init__()
        self.terminate_at_end = bool(terminate_at_end)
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
        # The layout above, by index: lambda, lambda_dot, lambda_ddot, p_ref, p_ref_dot, p_ref_ddot.
        lambda_prev, lambda_dot_prev = context.get_discrete_state(self._state).value().tolist()
        lambda_dot = float(self._lambda_dot.Eval(context)[0])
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

    def _Update(self, context, discrete_state):
        s = self.signals(context)
        discrete_state.get_mutable_value(self._state)[:] = s[0:2]  # lambda, lambda_dot
        if self.terminate_at_end and s[0] >= self.lambda_end:
            return EventStatus.ReachedTermination(self, "lambda reached lambda_end")
        return EventStatus.Succeeded()


def CheckPathConfig(config: PathConfig, where: str = "path") -> None:
    """The flower's fields (eq. (40)) and lambda's range."""
    c = Checker()
    c.vector(f"{where}.centre", config.centre, 3, "m")
    c.positive(f"{where}.radius", config.radius, "m")
    c.number(f"{where}.frequency", config.frequency, "1")
    c.number(f"{where}.phase", config.phase, "rad")
    c.number(f"{where}.lambda_start", config.lambda_start, "1")
    c.number(f"{where}.lambda_end", config.lambda_end, "1")
    c.require(
        f"{where}.lambda_end",
        config.lambda_end,
        config.lambda_end > config.lambda_start,
        f"> {where}.lambda_start",
    )


def AddPathSource(
    builder,
    config: PathConfig,
    *,
    period: float = ALGORITHM_PERIOD_S,
    where: str = "path",
    name: str = "path_source",
):
    """Adds the path source of the flower ``config`` describes, checked, named ``name``.

    It ends the simulation at the tick lambda reaches its end (``terminate_at_end``).

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it (``where.field``).
    """
    CheckPathConfig(config, where)
    flower = FlowerPath(config.centre, config.radius, config.frequency, config.phase)
    source = PathSource(
        flower,
        lambda_start=config.lambda_start,
        lambda_end=config.lambda_end,
        period=period,
        terminate_at_end=True,
    )
    return builder.AddNamedSystem(name, source)
