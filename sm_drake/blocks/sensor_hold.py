"""The robot's sensors, sampled every T_R and held, Section 7.3 (i).

At every algorithm tick k the block outputs the robot's state sampled at the
last T_R instant; at a sampling tick (k a multiple of T_R / T) that is the
state at this very tick, so the Main Loop's GetSensorReadings() sees fresh
readings with no extra delay. Sampling is decided by an integer tick count,
not by comparing floating-point times.

===============  =====  ==========  ================================
port             size   units       meaning
===============  =====  ==========  ================================
in  ``state``    nq+nv  rad, rad/s  the robot's true state [q; qdot]
out ``q``        nq     rad         the last sample of q
out ``qdot``     nv     rad/s       the last sample of qdot
out ``signals``  nq+nv              q, qdot
===============  =====  ==========  ================================
"""

from __future__ import annotations

import numpy as np

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    ROBOT_PERIOD_S,
    Checker,
    FieldPaths,
    JointControllerConfig,
    PerturbationConfig,
    ticks_per_sample,
)


class SensorHold(TickSystem):
    """Sample-and-hold of the robot's state at T_R, evaluated every tick T.

    Args:
        num_positions, num_velocities: sizes of q and qdot.
        sample_period: T_R, s.
        period: the algorithm period T, s.
        noise_std: (rad, rad/s) standard deviations of Gaussian noise on q and qdot, per sample.
        latency_ticks: 1 gives the readings one more tick of latency (the previous tick's state).
        seed: the noise generator's seed.
    """

    def __init__(
        self,
        num_positions: int,
        num_velocities: int,
        *,
        sample_period: float = ROBOT_PERIOD_S,
        period: float = ALGORITHM_PERIOD_S,
        noise_std=(0.0, 0.0),
        latency_ticks: int = 0,
        seed: int = 0,
    ):
        super().__init__()
        check = Checker("SensorHold")
        check.multiple("sample_period", sample_period, period, "{period}", refers=("period",))
        for i in range(2):
            check.at_least(f"noise_std[{i}]", noise_std[i], 0, "a number >= 0")
        check.require("latency_ticks", latency_ticks, latency_ticks in (0, 1), "0 or 1")
        whole = isinstance(seed, int | np.integer) and 0 <= seed < 2**63
        check.require("seed", seed, whole, "a whole number >= 0")
        self._ticks = ticks_per_sample(sample_period, period)
        self._n = num_positions + num_velocities
        self._std = np.concatenate(
            [np.full(num_positions, noise_std[0]), np.full(num_velocities, noise_std[1])]
        )
        self._noisy = bool(np.any(self._std > 0))
        self._seed = int(seed)
        self._latency = latency_ticks
        self._state_in = self.DeclareVectorInputPort("state", self._n)
        # One state vector (one read per tick): [ticks since t = 0, the held sample,
        # the input one tick ago (for the latency)].
        self._x = self.DeclareDiscreteState(1 + 2 * self._n)
        layout = SignalLayout([("q", num_positions, "rad"), ("qdot", num_velocities, "rad/s")])
        self._DeclareSignals(layout, self._CalcSignals)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _CalcSignals(self, context, s):
        self.CalcSignals(context.get_discrete_state(self._x).value(), lambda: self._state_in.Eval(context), s)

    def CalcSignals(self, x, state_in, s) -> None:
        """Tick k's held (q, qdot) into ``s`` from the state ``x`` and ``state_in()``, the robot's
        state (called only at a sampling tick, without latency)."""
        tick = int(x[0])
        if tick % self._ticks == 0:
            if self._latency and tick > 0:
                s[:] = x[1 + self._n :]
            else:
                s[:] = state_in()
            if self._noisy:
                s[:] += self._std * self._noise(tick)
        else:
            s[:] = x[1 : 1 + self._n]

    def _noise(self, tick: int) -> np.ndarray:
        """The noise of the sample at ``tick``: a function of (seed, tick) alone, so the same in
        every context and every run, however often and in whatever order it is evaluated."""
        if getattr(self, "_noise_tick", None) != tick:
            draw = np.random.default_rng((self._seed, tick)).standard_normal(self._n)
            self._noise_tick, self._noise_value = tick, draw
        return self._noise_value

    def NextState(self, x, s, state_in) -> None:
        """Stores tick k's ``s`` (and, with latency, the robot's state ``state_in``) in ``x`` for tick k+1."""
        x[0] += 1
        x[1 : 1 + self._n] = s
        if self._latency:
            x[1 + self._n :] = state_in

    def _Update(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._x)
        self.NextState(x, self.signals(context), self._state_in.Eval(context) if self._latency else None)


def AddSensorHold(
    builder,
    config: JointControllerConfig,
    *,
    num_positions: int,
    num_velocities: int,
    period: float = ALGORITHM_PERIOD_S,
    perturbation: PerturbationConfig | None = None,
    where: str = "joint_controller",
    name: str = "sensor_hold",
) -> SensorHold:
    """Adds the sensors, sampled at the joint controller's period T_R, named ``name``.

    ``perturbation``: their noise and latency (default: exact readings).

    Raises:
        ScenarioError: a field of ``perturbation`` or ``config`` (``<where>.period``, T_R) is wrong;
            the message names it.
    """
    perturbation = perturbation or PerturbationConfig()
    fields = {
        "sample_period": f"{where}.period",
        "period": "simulation.algorithm_period",
        "noise_std[0]": "perturbation.sensor_noise_q",
        "noise_std[1]": "perturbation.sensor_noise_qdot",
    }
    with FieldPaths("perturbation", **fields):
        block = SensorHold(
            num_positions,
            num_velocities,
            sample_period=config.period,
            period=period,
            noise_std=(perturbation.sensor_noise_q, perturbation.sensor_noise_qdot),
            latency_ticks=perturbation.latency_ticks,
            seed=perturbation.seed,
        )
    return builder.AddNamedSystem(name, block)
