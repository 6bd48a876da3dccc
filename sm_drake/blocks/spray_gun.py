"""The spray gun's on/off logic and flow, Sections 7.1.1 and 6.

The gun paints only while the tracking error is small: on while |e_p| is
below ``error_threshold``. Its flow is 1 when on, or, with
``proportional_flow``, the actual tcp speed over p_dot_max, so that every
point of the path gets the same paint (7.1.1). The block integrates the
painted length (the tcp's path length while on) and the time off.

======================  ====  =====  ===========================================================
port                    size  units  meaning
======================  ====  =====  ===========================================================
in  ``e_p``             3     m      tracking error
in  ``p_dot``           3     m/s    tcp velocity
out ``on``              1     1      1 while abs(e_p) < error_threshold
out ``flow``            1     1      1 when on, or abs(p_dot) / p_dot_max with proportional flow
out ``painted_length``  1     m      the tcp's path while on, so far
out ``time_off``        1     s      the time the gun was off, so far
out ``signals``         4            all of the above, in this order
======================  ====  =====  ===========================================================
"""

from __future__ import annotations

import math

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.robot.kinematics import FindFrame
from sm_drake.robot.models import ModelError
from sm_drake.scenario import ALGORITHM_PERIOD_S, Checker, FieldPaths, ScenarioError, SprayGunConfig


class SprayGun(TickSystem):
    """The spray gun block.

    Args:
        error_threshold: the gun is on while |e_p| is below this, m.
        p_dot_max: the speed at which the flow is 1 (proportional flow), m/s.
        proportional_flow: flow proportional to the tcp speed, else 1 when on.
        period: the algorithm period T, s.
    """

    def __init__(
        self,
        *,
        error_threshold: float,
        p_dot_max: float,
        proportional_flow: bool = False,
        period: float = ALGORITHM_PERIOD_S,
    ):
        super().__init__()
        Checker("SprayGun").positive("error_threshold", error_threshold, "m")
        self.error_threshold = float(error_threshold)
        self.p_dot_max = float(p_dot_max)
        self.proportional_flow = bool(proportional_flow)
        self.period = float(period)
        self._e_p = self.DeclareVectorInputPort("e_p", 3)
        self._p_dot = self.DeclareVectorInputPort("p_dot", 3)
        self._state = self.DeclareDiscreteState(2)  # painted length, time off, up to tick k-1
        layout = SignalLayout(
            [("on", None, "1"), ("flow", None, "1"), ("painted_length", None, "m"), ("time_off", None, "s")]
        )
        self._DeclareSignals(layout, self._CalcSignals)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _CalcSignals(self, context, s):
        e_p, p_dot = self._e_p.Eval(context), self._p_dot.Eval(context)
        self.CalcSignals(context.get_discrete_state(self._state).value(), e_p, p_dot, s)

    def CalcSignals(self, x, e_p, p_dot, s) -> None:
        """Tick k's signals into ``s`` from the state ``x`` (painted length, time off) and the
        kinematic controller's e_p and p_dot: the block's arithmetic, without a context."""
        ex, ey, ez = e_p.tolist()  # 3-vectors: scalar arithmetic is cheaper
        vx, vy, vz = p_dot.tolist()
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        on = math.sqrt(ex * ex + ey * ey + ez * ez) < self.error_threshold
        length, off = x.tolist()
        s[0] = 1.0 if on else 0.0
        s[1] = (min(1.0, speed / self.p_dot_max) if self.proportional_flow else 1.0) if on else 0.0
        s[2] = length + (speed * self.period if on else 0.0)
        s[3] = off + (0.0 if on else self.period)

    def NextState(self, x, s) -> None:
        """Stores tick k's painted length and time off in ``x`` for tick k+1."""
        x[:] = s[2:4]

    def _Update(self, context, discrete_state):
        self.NextState(discrete_state.get_mutable_value(self._state), self.signals(context))


def AddSprayGun(
    builder,
    config: SprayGunConfig,
    *,
    p_dot_max: float,
    period: float = ALGORITHM_PERIOD_S,
    plant=None,
    instance=None,
    where: str = "spray_gun",
    name: str = "spray_gun",
) -> SprayGun:
    """Adds the spray gun of ``config``, checked, named ``name``.

    ``p_dot_max``: the speed of flow 1 (``limits.p_dot_max``), m/s. With ``plant``
    and ``instance`` (the robot), ``config.nozzle_frame`` must be one of its
    frames: the scene draws the spray cone there, and a wrong name is wrong
    whether a run draws it or not.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    if plant is not None:
        try:
            FindFrame(plant, instance, config.nozzle_frame)
        except ModelError as error:
            raise ScenarioError(f"{where}.nozzle_frame: {error}") from None
    with FieldPaths(where, p_dot_max="limits.p_dot_max"):
        block = SprayGun(
            error_threshold=config.error_threshold,
            p_dot_max=p_dot_max,
            proportional_flow=config.proportional_flow,
            period=period,
        )
    return builder.AddNamedSystem(name, block)
