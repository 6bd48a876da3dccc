"""The end-of-run summary of a simulation: what a user checks first."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sm_drake.run.metrics import SPEED_TOLERANCE, AfterTransient, TrackingError
from sm_drake.run.simulate import SimulationResult
from sm_drake.scenario import JointSpeedLimits

RINGING_WINDOW = 0.1  # s, the moving average that ringing is measured against


def Ringing(t: np.ndarray, qdot: np.ndarray, after: float, window: float = RINGING_WINDOW) -> np.ndarray:
    """Per joint, the RMS of qdot minus its centred moving average over ``window``, for t > ``after``.

    Only where the whole window lies within the run; zeros when no sample qualifies.
    """
    n = max(1, round(float(window / np.median(np.diff(t))))) if len(t) > 1 else 1
    if len(t) < n:
        return np.zeros(qdot.shape[1])
    kernel = np.ones(n) / n
    h = n // 2
    centre = slice(h, h + len(t) - n + 1)
    keep = t[centre] > after
    if not keep.any():
        return np.zeros(qdot.shape[1])
    rms = [
        np.sqrt(np.mean((qdot[centre, j] - np.convolve(qdot[:, j], kernel, mode="valid"))[keep] ** 2))
        for j in range(qdot.shape[1])
    ]
    return np.array(rms)


@dataclass
class ConstraintSummary:
    block: str  # path_conditioning, redundancy_resolution, speed_auto_regulation
    name: str  # the paper's subscript
    unit: str
    largest_sigma: float  # max over the run (after the transient for the RRS and SAA), > 0 is a violation
    time_active: float  # s with phi >= 0 (PCA, RRS) or with the switch off (SAA)


@dataclass
class AmplitudeSummary:
    """How often the switching amplitude was below the lower bound (22) or (30) while active."""

    block: str
    time_below: float  # s with u+ < bound while a constraint was active
    first_below: float | None  # s, the first such tick
    worst_ratio: float  # the least u+ / bound over those ticks (1 when never below)


@dataclass
class TorqueSummary:
    """The joint controller's torques against the actuators' effort limits (the plant clamps them)."""

    time_saturated: float  # s with some |tau_i| above its limit
    worst_joint: int  # 1-based
    worst_ratio: float  # the largest |tau_i| / limit


@dataclass
class RunSummary:
    scenario: str
    completed: bool
    task_time: float | None  # s, when lambda reached lambda_end
    simulated_time: float  # s
    transient: float  # s, excluded from the statistics marked "after"
    initial_error: float  # |e_p(0)|, m
    error_max: float  # max |e_p| after the transient, m
    error_rms: float  # RMS |e_p| after the transient, m
    speed_max: float  # max |p_dot| of the true tcp after the transient, m/s
    speed_limit: float  # m/s
    joint_speed_max: float  # max |qdot_i| after the transient, of the joint nearest its own limit, rad/s
    joint_speed_joint: int  # which joint, 1-based
    joint_speed_limit: float  # that joint's limit, rad/s
    joint_speed_time_above: float  # s after the transient with a |qdot_i| over its limit + 5 %
    ringing: float  # the largest per-joint Ringing() after the transient, rad/s
    ringing_joint: int  # which joint, 1-based
    constraints: list[ConstraintSummary]
    amplitudes: list[AmplitudeSummary]
    torques: TorqueSummary | None  # None offline: the integrator robot has no torques
    painted_length: float  # the tcp's path length while the gun was on, m
    gun_off_time: float  # s
    wall_time: float  # s
    real_time_factor: float  # simulated s per wall s

    def format(self, title: str = "sm-drake run") -> str:
        lines = [f"{title}: {self.scenario}"]
        if self.completed:
            lines.append(f"  task completed: lambda reached its end at t = {self.task_time:.3f} s")
        else:
            lines.append(f"  task NOT completed: lambda did not reach its end in {self.simulated_time:.3f} s")
        after = f"after {self.transient:g} s"
        lines += [
            f"  tracking error: initial {self.initial_error * 1e3:.1f} mm; {after}: "
            f"max {self.error_max * 1e3:.2f} mm, RMS {self.error_rms * 1e3:.2f} mm",
            f"  peak tcp speed {after}: {self.speed_max:.3f} m/s (limit {self.speed_limit:g})",
            f"  peak joint speed {after}: {self.joint_speed_max:.3f} rad/s, joint {self.joint_speed_joint} "
            f"(limit {self.joint_speed_limit:g}); above its limit + {SPEED_TOLERANCE:.0%} for "
            f"{self.joint_speed_time_above:.3f} s",
            f"  joint speed ringing {after}: {self.ringing:.4f} rad/s RMS about the "
            f"{RINGING_WINDOW * 1e3:g} ms moving average, joint {self.ringing_joint}",
            f"  spray gun: painted {self.painted_length:.3f} m of path, off for {self.gun_off_time:.3f} s",
            "",
            f"  {'block':<22} {'constraint':<10} {'largest sigma':>14} {'unit':<6} "
            f"{'violated':>8} {'active s':>9}",
        ]
        for c in self.constraints:
            violated = "yes" if c.largest_sigma > 0 else "no"
            lines.append(
                f"  {c.block:<22} {c.name:<10} {c.largest_sigma:14.4g} {c.unit:<6} {violated:>8} "
                f"{c.time_active:9.3f}"
            )
        lines += [
            "  (sigma <= 0 holds the constraint; RRS and SAA columns are after the transient)",
            "",
        ]
        for a in self.amplitudes:
            if a.first_below is None:
                lines.append(f"  {a.block}: the switching amplitude stayed above its lower bound")
            else:
                lines.append(
                    f"  {a.block}: amplitude BELOW its lower bound for {a.time_below:.3f} s "
                    f"(first at t = {a.first_below:.3f} s; as low as {a.worst_ratio:.2f} of the bound)"
                )
        torque = self.torques
        if torque is None:
            lines.append("  torques: none (offline: the robot is an integrator, q_dot = qdot_d)")
        elif torque.time_saturated > 0:
            lines.append(
                f"  torques SATURATED at the effort limits for {torque.time_saturated:.3f} s "
                f"(joint {torque.worst_joint} asked for {torque.worst_ratio:.2f} x its limit)"
            )
        else:
            lines.append(
                f"  torques within the effort limits "
                f"(at most {torque.worst_ratio:.2f} x, joint {torque.worst_joint})"
            )
        lines += [
            "",
            f"  wall time {self.wall_time:.2f} s, real-time factor {self.real_time_factor:.2f}",
        ]
        return "\n".join(lines)


def _torques(result: SimulationResult) -> TorqueSummary:
    plant, robot = result.handles.plant, result.handles.robot
    T = result.scenario.simulation.algorithm_period
    limits = np.array(
        [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices(robot)]
    )
    tau = np.abs(result.signals["joint_controller"]["tau"]) / limits
    worst = int(np.argmax(tau.max(axis=0))) if tau.size else 0
    return TorqueSummary(
        time_saturated=float((tau > 1).any(axis=1).sum() * T),
        worst_joint=worst + 1,
        worst_ratio=float(tau[:, worst].max()) if tau.size else 0.0,
    )


def summarize(result: SimulationResult) -> RunSummary:
    """The summary of one run (RRS constraints and speeds from the true robot state)."""
    scenario = result.scenario
    T = scenario.simulation.algorithm_period
    transient = scenario.simulation.transient
    after = AfterTransient(result.t, transient)
    e_p = result.signals["kinematic_controller"]["e_p"]
    error_max, error_rms = TrackingError(e_p, after)
    speed = np.linalg.norm(result.tcp_velocity(), axis=1)
    joint_speed = np.abs(result.qdot[after])
    joint_limits = JointSpeedLimits(scenario.limits, joint_speed.shape[1])
    joint = int(np.argmax(joint_speed.max(axis=0) / joint_limits))  # the nearest to (or past) its own limit
    above = (joint_speed > joint_limits * (1 + SPEED_TOLERANCE)).any(axis=1)
    ringing = Ringing(result.t, result.qdot, transient)
    handles = result.handles
    rows: list[ConstraintSummary] = []

    pca = result.signals["path_conditioning"]
    units = [c.unit for c in handles.path_conditioning.constraints for _ in c.names]
    for i, name in enumerate(result.constraint_names["path_conditioning"]):
        rows.append(
            ConstraintSummary(
                "path_conditioning",
                name,
                units[i],
                float(pca["sigma"][:, i].max()),
                pca["active"][:, i].sum() * T,
            )
        )
    rrs = result.signals["redundancy_resolution"]
    sigma = result.configuration_sigma()
    units = [c.unit for c in handles.redundancy_resolution.constraints for _ in c.names]
    for i, name in enumerate(result.constraint_names["redundancy_resolution"]):
        rows.append(
            ConstraintSummary(
                "redundancy_resolution",
                name,
                units[i],
                float(sigma[after, i].max()),
                rrs["active"][after, i].sum() * T,
            )
        )
    saa = result.signals["speed_auto_regulation"]
    for constraint in handles.speed_auto_regulation.constraints:
        key = constraint.name.lower()
        rows.append(
            ConstraintSummary(
                "speed_auto_regulation",
                constraint.name,
                constraint.unit,
                float(saa[f"sigma_{key}"][after].max()),
                (saa[f"u_{key}"][after] == 0).sum() * T,
            )
        )
    amplitudes = []
    for block in ("path_conditioning", "redundancy_resolution"):
        signals = result.signals[block]
        active = signals["active"].any(axis=1) & (signals["u_plus_bound"] > 0)
        below = active & (signals["u_plus"] < signals["u_plus_bound"])
        ratios = signals["u_plus"][below] / signals["u_plus_bound"][below]
        amplitudes.append(
            AmplitudeSummary(
                block=block,
                time_below=float(below.sum() * T),
                first_below=float(result.t[below][0]) if below.any() else None,
                worst_ratio=float(ratios.min()) if below.any() else 1.0,
            )
        )
    torques = None if handles.offline else _torques(result)
    return RunSummary(
        scenario=scenario.name,
        completed=result.completed,
        task_time=result.task_time,
        simulated_time=result.simulated_time,
        transient=transient,
        initial_error=float(np.linalg.norm(e_p[0])),
        error_max=error_max,
        error_rms=error_rms,
        speed_max=float(speed[after].max()),
        speed_limit=scenario.limits.p_dot_max,
        joint_speed_max=float(joint_speed[:, joint].max()),
        joint_speed_joint=joint + 1,
        joint_speed_limit=float(joint_limits[joint]),
        joint_speed_time_above=float(above.sum() * T),
        ringing=float(ringing.max()),
        ringing_joint=int(np.argmax(ringing)) + 1,
        constraints=rows,
        amplitudes=amplitudes,
        torques=torques,
        painted_length=float(result.signals["spray_gun"]["painted_length"][-1]),
        gun_off_time=float(result.signals["spray_gun"]["time_off"][-1]),
        wall_time=result.wall_time,
        real_time_factor=result.real_time_factor,
    )
