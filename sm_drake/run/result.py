"""What a run returns and what it is watched for, the same for the Simulator's run and the Main Loop's.

:class:`SimulationResult` holds every signal of every tick (:func:`MakeResult`
makes it from the recorded rows); :class:`Watch` is what a run checks every
0.1 s of simulated time: progress, and Section 6's trap (lambda still for
``simulation.trap_time`` with constraints active); :func:`FirstNonFinite`
names where a NaN or an infinity came from. Used by
:func:`sm_drake.run.simulate.simulate` (Drake's Simulator over the diagram) and
:func:`sm_drake.run.main_loop.RunMainLoop` (the offline Main Loop without it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sm_drake.blocks.redundancy_resolution import ConfigurationSigmaAlong
from sm_drake.diagram import TrackingHandles
from sm_drake.errors import SmDrakeError
from sm_drake.run.metrics import TcpVelocity
from sm_drake.scenario import Scenario


class NonFiniteError(SmDrakeError, RuntimeError):
    """The run produced a NaN or an infinity; the log holds every tick up to it."""


class IntegrationError(SmDrakeError, RuntimeError):
    """Drake's simulator gave up (the plant's error control found no step small enough); the log
    holds every tick up to it."""


class TrappedError(SmDrakeError, RuntimeError):
    """lambda stood still with constraints active for ``simulation.trap_time`` (Section 6's trap)."""


TRAP_PROGRESS = 1e-3  # lambda must advance more than this per trap_time, 1


PROGRESS_INTERVAL_S = 0.1  # simulated time between progress reports
STEP_TICKS = 200  # at most this many ticks between two reports (0.1 s at 0.5 ms: about 50 ms of computing)
FLUSH_INTERVAL_S = 0.5  # simulated time between flushes of the MCAP log


@dataclass
class SimulationResult:
    """Everything a run produced, as numpy arrays over its ticks.

    ``signals[block][name]`` is the signal ``name`` of block ``block`` at every
    tick (rows: ticks); ``t`` the tick times. ``q`` and ``qdot`` are the
    robot's true (continuous) state at the ticks, not the sampled readings.
    """

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, dict[str, np.ndarray]]
    q: np.ndarray
    qdot: np.ndarray
    constraint_names: dict[str, tuple[str, ...]]
    completed: bool
    task_time: float | None
    wall_time: float
    handles: TrackingHandles = field(repr=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def simulated_time(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_time / self.wall_time if self.wall_time > 0 else math.inf

    def configuration_sigma(self) -> np.ndarray:
        """sigma of every RRS constraint at the robot's true q, (ticks, h); computed once."""
        if "sigma" not in self._cache:
            self._cache["sigma"] = self._configuration_sigma()
        return self._cache["sigma"]

    def tcp_velocity(self) -> np.ndarray:
        """The true tracked point's velocity J(q) qdot, (ticks, 3), m/s; computed once."""
        if "p_dot" not in self._cache:
            self._cache["p_dot"] = self._tcp_velocity()
        return self._cache["p_dot"]

    def _configuration_sigma(self) -> np.ndarray:
        # The constraint objects the RRS ran with, at the robot's true q.
        constraints = self.handles.redundancy_resolution.constraints
        return ConfigurationSigmaAlong(constraints, self.handles.kinematics, self.q)

    def _tcp_velocity(self) -> np.ndarray:
        return TcpVelocity(self.handles.kinematics, self.q, self.qdot)


class Watch:
    """What a run watches every 0.1 s of simulated time: progress, and Section 6's trap (lambda still
    for ``simulation.trap_time`` with constraints active), for the diagram's run and the Main Loop's."""

    def __init__(self, handles, progress=None):
        self._handles, self._progress = handles, progress
        self._trap_time = handles.scenario.simulation.trap_time
        self._history = [(0.0, handles.path_source.lambda_start)]  # (t, lambda) at every report

    def Chunk(self, t: float, lam: float, signals: Callable[[], dict]) -> None:
        """At time t with lambda ``lam``; ``signals()``: the blocks' signals now (:func:`SignalsIn`).

        Raises:
            TrappedError: lambda has not moved for trap_time and a constraint is active.
        """
        history, trap_time = self._history, self._trap_time
        history.append((t, lam))
        if trap_time > 0 and t >= trap_time:
            earlier = next(value for time_, value in reversed(history) if time_ <= t - trap_time + 1e-9)
            if lam - earlier <= TRAP_PROGRESS:
                now = signals()
                if active := ActiveConstraints(self._handles, now):
                    raise TrappedError(_TrapReport(now, t, lam, trap_time, active))
        if self._progress is not None:
            self._progress(t, lam)


def ActiveConstraints(handles, now: dict[str, dict]) -> list[str]:
    """The constraints active in the signals ``now`` (the PCA's and the RRS's, and the SAA's groups that
    hold lambda's speed)."""
    blocks = handles.blocks()
    active = []
    for name in ("path_conditioning", "redundancy_resolution"):
        flags = now[name]["active"]
        active += [c for c, on in zip(blocks[name].names, flags, strict=True) if on]
    saa = now["speed_auto_regulation"]
    active += [c.name for c in blocks["speed_auto_regulation"].constraints if saa[f"u_{c.name.lower()}"] == 0]
    return active


def _TrapReport(now: dict[str, dict], t: float, lam: float, trap_time: float, active: list[str]) -> str:
    """Where the run is stuck and which constraints hold it."""
    where = ", ".join(f"{x:.4f}" for x in now["kinematic_controller"]["p"])
    return (
        f"trapped at t = {t:.3f} s: lambda = {lam:.4f} has not moved for {trap_time:g} s; "
        f"tcp at [{where}] m; active constraints: {', '.join(active)}"
    )


def FirstNonFinite(now) -> str | None:
    """The first block.signal, in the data flow's order, not all finite (None: all are); ``now``: (block
    name, its signals) pairs, taken one at a time (a block after a fault is not computed)."""
    for name, values in now:
        for signal, value in values.items():
            if signal == "u_plus_bound":
                continue  # infinite when transversality fails: a fact, not a fault
            if not np.isfinite(value).all():
                return f"{name}.{signal}"
    return None


def MakeResult(scenario, handles, t, rows: dict[str, np.ndarray], wall_time: float) -> SimulationResult:
    """The result of a run from its recorded rows: tick times ``t`` and block name (and "robot") ->
    (ticks, size) rows."""
    signals = {name: block.signal_layout.unpack(rows[name]) for name, block in handles.blocks().items()}
    state = rows["robot"]
    nq = handles.plant.num_positions(handles.robot)
    lam = signals["path_source"]["lambda"]
    reached = np.flatnonzero(lam >= handles.path_source.lambda_end)
    task_time = float(t[reached[0]]) if len(reached) else None
    return SimulationResult(
        scenario=scenario,
        t=t,
        signals=signals,
        q=state[:, :nq].copy(),
        qdot=state[:, nq:].copy(),
        constraint_names=handles.constraint_names(),
        completed=task_time is not None,
        task_time=task_time,
        wall_time=wall_time,
        handles=handles,
    )
