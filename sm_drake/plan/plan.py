"""Plans, Section 6: what a plan is, and the plan an offline run makes.

"The proposed method ... can be executed either online or offline. The latter
requires the robot model (e.g., it is typically approximated to an integrator
...) and, as part of the planning stage, allows to anticipate the trap
situations ... The result is a sequence of joint velocities {qdot_d0,
qdot_d1, ...} to be sent to the robot joint controllers ... The ideal
situation is a hybrid execution".

- :class:`Plan` holds {t_k, q_k, qdot_d_k} at the command period T_R and the
  planning stage's checks of the run that made it
  (:func:`sm_drake.run.checks.CheckRun`); :func:`PlanFromRun` makes the plan
  of an offline run.
- The rest of Section 6 beside this module: :func:`sm_drake.plan.offline.MakePlan`
  (the offline run that makes one), :mod:`sm_drake.plan.file` (its MCAP and
  CSV files, :func:`~sm_drake.plan.file.LoadPlan`), :mod:`sm_drake.plan.requirements`
  (a plan refused for another robot or scenario, or for a failed check) and
  :mod:`sm_drake.plan.execution` (hybrid and open-loop execution).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sm_drake.errors import SmDrakeError
from sm_drake.run.checks import CheckRun, PlanCheck
from sm_drake.run.simulate import SimulationResult
from sm_drake.scenario import Scenario, ticks_per_sample


class PlanError(SmDrakeError, ValueError):
    """A plan that cannot be used: unreadable, made for another scenario, or failed its check."""


@dataclass
class Plan:
    """A joint-velocity plan: sample k is q_k at t_k and qdot_d_k held over [t_k, t_k + T_R).

    After the last sample the robot stops (qdot_d = 0).
    """

    scenario: Scenario
    t: np.ndarray  # (N,) s
    lam: np.ndarray  # (N,) lambda at t_k (the path parameter), rad
    q: np.ndarray  # (N, nq) rad
    qdot_d: np.ndarray  # (N, nv) rad/s
    p: np.ndarray  # (N, 3) m, the tcp at q_k
    period: float  # T_R, s
    joints: tuple[str, ...]
    task_time: float | None  # s, when lambda reached its end offline
    checks: list[PlanCheck] = field(default_factory=list)
    source: str = ""  # the file it was loaded from

    @property
    def passed(self) -> bool:
        """Every check passed (a plan with no checks on record has not passed)."""
        return bool(self.checks) and all(check.passed for check in self.checks)

    def failures(self) -> list[str]:
        if not self.checks:
            return ["no checks on record"]
        return [check.format() for check in self.checks if not check.passed]

    def format(self) -> str:
        lines = [
            f"  plan: {len(self.t)} samples at {self.period * 1e3:g} ms, {self.t[-1] + self.period:.3f} s"
        ]
        lines += [f"  check {check.format()}" for check in self.checks]
        lines.append(f"  plan check: {'passed' if self.passed else 'FAILED'}")
        return "\n".join(lines)


def PlanFromRun(result: SimulationResult) -> Plan:
    """The plan an offline run made: its state and command at every T_R instant."""
    scenario = result.scenario
    T, T_R = scenario.simulation.algorithm_period, scenario.joint_controller.period
    ticks = ticks_per_sample(T_R, T)
    rows = np.arange(0, len(result.t), ticks)
    rrs = result.signals["redundancy_resolution"]
    command = rrs["qdot_d_sat"]  # what the robot was sent (qdot_d itself unless limits.saturate_commands)
    q = result.q[rows]
    return Plan(
        scenario=scenario,
        t=rows * T,
        lam=result.signals["path_source"]["lambda"][rows].copy(),
        q=q,
        qdot_d=command[rows].copy(),
        p=TcpPositions(result.handles.kinematics, q),
        period=T_R,
        joints=_joint_names(result.handles),
        task_time=result.task_time,
        checks=CheckRun(result),
    )


def _joint_names(handles) -> tuple[str, ...]:
    plant = handles.plant
    return tuple(
        plant.get_joint(i).name()
        for i in plant.GetJointIndices(handles.robot)
        if plant.get_joint(i).num_velocities()
    )


def TcpPositions(kinematics, q: np.ndarray) -> np.ndarray:
    out = np.empty((len(q), 3))
    for i, q_k in enumerate(q):
        kinematics.set_positions(q_k)
        out[i] = kinematics.tcp_position()
    return out
