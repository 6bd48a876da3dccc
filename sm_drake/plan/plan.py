"""Plans, Section 6: what a plan is, the checks of the planning stage, and which scenario it fits.

"The proposed method ... can be executed either online or offline. The latter
requires the robot model (e.g., it is typically approximated to an integrator
...) and, as part of the planning stage, allows to anticipate the trap
situations ... The result is a sequence of joint velocities {qdot_d0,
qdot_d1, ...} to be sent to the robot joint controllers ... The ideal
situation is a hybrid execution".

- :class:`Plan` holds {t_k, q_k, qdot_d_k} at the command period T_R;
  :func:`CheckRun` makes the planning stage's checks on a run and
  :func:`PlanFromRun` the plan of an offline run.
- :func:`RequireMatchingScenario` refuses a plan made for another robot or
  scenario, :func:`RequirePassed` one that failed its check.
- The rest of Section 6 beside this module: :func:`sm_drake.apps.offline.MakePlan`
  (the offline run that makes one), ``sm_drake.apps.plan_file`` (its MCAP and
  CSV files, :func:`~sm_drake.apps.plan_file.LoadPlan`) and
  ``sm_drake.apps.plan_execution`` (hybrid and open-loop execution).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sm_drake.run.checks import CheckRun, PlanCheck
from sm_drake.run.simulate import SimulationResult
from sm_drake.scenario import Scenario, ticks_per_sample

# What shapes the plan: a scenario that differs here needs a plan of its own.
# (spray_gun, joint_controller.K_dj, perturbation and the rest of simulation do not.)
PLANNED_FIELDS = (
    "robot",
    "limits",
    "path",
    "speed_auto_regulation",
    "path_conditioning",
    "kinematic_controller",
    "redundancy_resolution",
    "joint_controller.period",
    "simulation.algorithm_period",
)


class PlanError(ValueError):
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


def _flatten(value, prefix: str = ""):
    """(dotted key, leaf value) pairs of a scenario's fields; list items of a dataclass get their type."""
    if hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            yield from _flatten(getattr(value, name), f"{prefix}.{name}" if prefix else name)
    elif isinstance(value, list | tuple) and any(hasattr(item, "__dataclass_fields__") for item in value):
        yield f"{prefix}.count", len(value)
        for i, item in enumerate(value):
            yield f"{prefix}.{i}.type", type(item).__name__
            yield from _flatten(item, f"{prefix}.{i}")
    else:
        yield prefix, value


def ScenarioDifferences(planned: Scenario, scenario: Scenario) -> list[tuple[str, object, object]]:
    """(field, plan's value, scenario's value) for every field of :data:`PLANNED_FIELDS` that differs."""
    mine = dict(_flatten(planned))
    theirs = dict(_flatten(scenario))
    out = []
    for key in sorted(set(mine) | set(theirs)):
        if not any(key == f or key.startswith(f + ".") for f in PLANNED_FIELDS):
            continue
        a, b = mine.get(key), theirs.get(key)
        if a != b:
            out.append((key, a, b))
    return out


def RequireMatchingScenario(plan: Plan, scenario: Scenario) -> None:
    """Raises PlanError if ``plan`` was made for another robot or another scenario."""
    if plan.scenario.robot.model != scenario.robot.model:
        raise PlanError(
            f"plan {plan.source} was made for robot {plan.scenario.robot.model}; "
            f"this scenario's robot is {scenario.robot.model}"
        )
    differences = ScenarioDifferences(plan.scenario, scenario)
    if differences:
        key, a, b = differences[0]
        more = f" (and {len(differences) - 1} more)" if len(differences) > 1 else ""
        raise PlanError(
            f"plan {plan.source} was made for another scenario ({plan.scenario.name!r}): "
            f"{key} is {a!r} in the plan, {b!r} here{more}; make a plan for this one with sm-drake plan"
        )


def RequirePassed(plan: Plan) -> None:
    """Raises PlanError if ``plan`` failed its check (the hybrid execution runs only checked plans)."""
    if not plan.passed:
        failures = "; ".join(plan.failures())
        raise PlanError(f"plan {plan.source} failed its check: {failures}{RemedyHint(plan)}")


def RemedyHint(plan: Plan) -> str:
    """Section 6's remedy, when a speed check failed and the commands were not saturated."""
    speeds = [c for c in plan.checks if not c.passed and "speed" in c.name]
    if speeds and not plan.scenario.limits.saturate_commands:
        return (
            "; saturating the commands keeps the speeds within their limits: "
            "sm-drake plan --set limits.saturate_commands=true"
        )
    return ""
