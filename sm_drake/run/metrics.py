"""A run's figures, computed one way for every report: the summary and run's exit 6
(:mod:`sm_drake.run.summary`, :mod:`sm_drake.run.checks`), the figures' captions
(:mod:`sm_drake.studies.figure_claims`), the benchmarks and the QP baselines
(:mod:`sm_drake.studies.bench`) and Monte Carlo (:mod:`sm_drake.studies.montecarlo`).

Every figure "after the transient" is over the ticks with t > ``simulation.transient`` (all of
them for a run shorter than it); the constraints and speeds are the true robot's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sm_drake.scenario import JointSpeedLimits

# What "within the limits" means for a run's results (the tests, the plan check, the figures):
CONSTRAINT_TOLERANCE = 1e-3  # the chattering band: largest sigma accepted, in its unit (m, 1, rad)
SPEED_TOLERANCE = 0.05  # a speed may exceed its limit by this fraction


def AfterTransient(t: np.ndarray, transient: float) -> np.ndarray:
    """The ticks after the transient, t > ``transient``; every tick when none is (a short run)."""
    after = t > transient
    return after if after.any() else np.ones_like(t, dtype=bool)


def TrackingError(e_p: np.ndarray, after: np.ndarray) -> tuple[float, float]:
    """(max, RMS) of the tracking error |e_p| over the ticks ``after``, m."""
    e = np.linalg.norm(e_p[after], axis=1)
    return float(e.max()), float(math.sqrt(np.mean(e**2)))


def Violation(sigma: np.ndarray) -> float:
    """How far the largest sigma went above 0, in its unit (0: never)."""
    return float(max(0.0, sigma.max(initial=0.0)))


def TcpVelocity(kinematics, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The true tracked point's velocity J(q) qdot at each tick, (ticks, 3), m/s."""
    return kinematics.tcp_velocities(q, qdot)


def SpeedViolation(qdot: np.ndarray, qdot_max: np.ndarray) -> float:
    """How far the fastest joint, against its own limit, went above it, rad/s (0: never)."""
    return float(max(0.0, (np.abs(qdot) - qdot_max).max(initial=0.0)))


@dataclass(frozen=True)
class RunMetrics:
    """The figures the studies compare runs by, each after the transient."""

    task_time: float | None  # s, when lambda reached lambda_end (None: it did not)
    pca_violation: float  # m, the largest PCA sigma above 0 (p*'s planes)
    rrs_violation: float  # m, 1 or rad, the largest RRS sigma above 0, at the true q
    joint_speed_violation: float  # rad/s, the largest |qdot_i| above its own limit
    error_max: float  # m, max |e_p|
    error_rms: float  # m, RMS |e_p|

    @classmethod
    def Of(
        cls,
        *,
        t: np.ndarray,
        e_p: np.ndarray,
        workspace_sigma: np.ndarray,
        configuration_sigma: np.ndarray,
        qdot: np.ndarray,
        limits,
        transient: float,
        task_time: float | None,
    ) -> RunMetrics:
        """The figures of a run's per-tick arrays (any controller's: the scheme's or a baseline's)."""
        after = AfterTransient(t, transient)
        error_max, error_rms = TrackingError(e_p, after)
        qdot_max = JointSpeedLimits(limits, qdot.shape[1])
        return cls(
            task_time=task_time,
            pca_violation=Violation(workspace_sigma[after]),
            rrs_violation=Violation(configuration_sigma[after]),
            joint_speed_violation=SpeedViolation(qdot[after], qdot_max),
            error_max=error_max,
            error_rms=error_rms,
        )

    @classmethod
    def OfRun(cls, result) -> RunMetrics:
        """The figures of a :class:`~sm_drake.run.simulate.SimulationResult`."""
        scenario = result.scenario
        return cls.Of(
            t=result.t,
            e_p=result.signals["kinematic_controller"]["e_p"],
            workspace_sigma=result.signals["path_conditioning"]["sigma"],
            configuration_sigma=result.configuration_sigma(),
            qdot=result.qdot,
            limits=scenario.limits,
            transient=scenario.simulation.transient,
            task_time=result.task_time,
        )
