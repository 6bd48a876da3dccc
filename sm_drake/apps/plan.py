"""Offline plans, Section 6: make one, save it, load it, execute it.

"The proposed method ... can be executed either online or offline. The latter
requires the robot model (e.g., it is typically approximated to an integrator
...) and, as part of the planning stage, allows to anticipate the trap
situations ... The result is a sequence of joint velocities {qdot_d0,
qdot_d1, ...} to be sent to the robot joint controllers ... The ideal
situation is a hybrid execution".

- :func:`MakePlan` runs the scheme against the integrator robot
  (``simulate(offline=True)``), samples {t_k, q_k, qdot_d_k} at the command
  period T_R and checks it (:func:`CheckRun`). The plan file is the offline
  run's whole MCAP log plus a ``/plan`` channel and ``plan`` metadata; a CSV
  copy is optional (docs/log.md gives both layouts).
- :func:`LoadPlan` reads either back; :func:`RequireMatchingScenario` refuses
  a plan made for another robot or scenario, :func:`RequirePassed` one that
  failed its check.
- :func:`ExecuteHybrid` runs the scheme online on the plant, a checked plan
  beside it as the reference, and compares them (:class:`PlanComparison`).
- :func:`ReplayOpenLoop` sends the plan's qdot_d to the joint controller
  with no scheme in the loop, as a robot controller replaying it would.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
import numpy as np
import orjson
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.apps.simulate import FLUSH_INTERVAL_S, RunDiagram, SimulationResult, simulate
from sm_drake.apps.summary import CONSTRAINT_TOLERANCE, SPEED_TOLERANCE, RunSummary, summarize
from sm_drake.blocks.plan_player import PlanPlayer
from sm_drake.blocks.sensor_hold import ticks_per_sample
from sm_drake.diagram import AddPlantAndJointController, MakeKinematics
from sm_drake.log.mcap_log import (
    CheckLogPath,
    LogReadError,
    McapLogger,
    ReadJsonLog,
    RunLog,
    robot_layout,
)
from sm_drake.robot.models import MakePlant
from sm_drake.scenario import DumpScenario, ParseScenario, Scenario, ScenarioError, ValidateScenario

PLAN_FORMAT = "sm-drake plan 1"
PLAN_TOPIC = "/plan"
# What shapes the plan: a scenario that differs here needs a plan of its own.
# (spray_gun, joint_controller.K_dj, perturbation and the rest of simulation do not.)
PLANNED_FIELDS = (
    "robot",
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
class PlanCheck:
    """One check of a plan: ``value`` against ``limit`` (passed when value <= limit)."""

    name: str
    value: float
    limit: float
    unit: str
    detail: str = ""  # where: the worst constraint or joint

    @property
    def passed(self) -> bool:
        return bool(self.value <= self.limit)

    def format(self) -> str:
        verdict = "ok" if self.passed else "FAILED"
        where = f" ({self.detail})" if self.detail else ""
        if self.unit == "flag":  # a yes/no check: value 0 is yes
            return f"{self.name}: {'yes' if self.passed else 'no'}{where}: {verdict}"
        return f"{self.name}: {self.value:.4g} {self.unit}{where}, limit {self.limit:.4g}: {verdict}"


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


def CheckRun(result: SimulationResult, summary: RunSummary | None = None) -> list[PlanCheck]:
    """The checks of Section 6's planning stage on a run (``summary``: its summary, if made already).

    Task completed; the workspace (PCA) and configuration (RRS) constraints
    held within :data:`CONSTRAINT_TOLERANCE`; the tcp and joint speeds within
    their limits + :data:`SPEED_TOLERANCE` after the transient. A trap stops
    the run before any check (:class:`~sm_drake.apps.simulate.TrappedError`).
    """
    summary = summary or summarize(result)
    checks = [
        PlanCheck(
            "task completed",
            0.0 if result.completed else 1.0,
            0.0,
            "flag",
            f"lambda reached its end at {result.task_time:.3f} s"
            if result.completed
            else f"lambda short of its end at {result.simulated_time:.3f} s",
        )
    ]
    for block, label in (
        ("path_conditioning", "workspace constraints (PCA, on p*)"),
        ("redundancy_resolution", "configuration constraints (RRS, after the transient)"),
    ):
        rows = [row for row in summary.constraints if row.block == block]
        if rows:
            worst = max(rows, key=lambda row: row.largest_sigma)
            checks.append(
                PlanCheck(
                    f"{label} largest sigma",
                    worst.largest_sigma,
                    CONSTRAINT_TOLERANCE,
                    worst.unit,
                    worst.name,
                )
            )
    checks.append(
        PlanCheck(
            "tcp speed after the transient",
            summary.speed_max,
            summary.speed_limit * (1 + SPEED_TOLERANCE),
            "m/s",
            f"limit {summary.speed_limit:g} + {SPEED_TOLERANCE:.0%}",
        )
    )
    checks.append(
        PlanCheck(
            "joint speed after the transient",
            summary.joint_speed_max,
            summary.joint_speed_limit * (1 + SPEED_TOLERANCE),
            "rad/s",
            f"joint {summary.joint_speed_joint}; limit {summary.joint_speed_limit:g} + {SPEED_TOLERANCE:.0%}",
        )
    )
    return checks


def PlanFromRun(result: SimulationResult) -> Plan:
    """The plan an offline run made: its state and command at every T_R instant."""
    scenario = result.scenario
    T, T_R = scenario.simulation.algorithm_period, scenario.joint_controller.period
    ticks = ticks_per_sample(T_R, T)
    rows = np.arange(0, len(result.t), ticks)
    rrs = result.signals["redundancy_resolution"]
    command = rrs["qdot_d_sat" if scenario.speed_auto_regulation.saturate_commands else "qdot_d"]
    q = result.q[rows]
    return Plan(
        scenario=scenario,
        t=rows * T,
        lam=result.signals["path_source"]["lambda"][rows].copy(),
        q=q,
        qdot_d=command[rows].copy(),
        p=_tcp_positions(result.handles.kinematics, q),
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


def _tcp_positions(kinematics, q: np.ndarray) -> np.ndarray:
    out = np.empty((len(q), 3))
    for i, q_k in enumerate(q):
        kinematics.set_positions(q_k)
        out[i] = kinematics.tcp_position()
    return out


def MakePlan(
    scenario: Scenario,
    *,
    out: str | Path,
    csv_path: str | Path | None = None,
    overwrite: bool = False,
    progress=None,
) -> tuple[Plan, SimulationResult]:
    """Runs ``scenario`` offline and writes the plan to ``out`` (MCAP) and ``csv_path``.

    Neither file is touched if either exists and ``overwrite`` is False
    (:class:`~sm_drake.log.mcap_log.LogExistsError`), nor if the run does not end
    normally: the offline run records to ``out`` + ``.partial``, renamed to
    ``out`` once its plan is written. The plan is written whether or not it
    passes its check; a trapped or non-finite run raises as
    :func:`~sm_drake.apps.simulate.simulate` does and leaves the partial log (valid
    up to the stop, without ``/plan``) for a look, and any earlier plan as it was.
    """
    out = Path(out)
    CheckLogPath(out, overwrite=overwrite)
    if csv_path is not None:
        CheckLogPath(csv_path, overwrite=overwrite)
        Path(csv_path).parent.mkdir(parents=True, exist_ok=True)  # fails now, not after the run
    made = {}

    def add_plan(result, context, writer):
        plan = made["plan"] = PlanFromRun(result)
        plan.source = str(out)
        _WritePlanChannel(plan, context, writer, role="plan")

    partial = PartialPath(out)
    result = simulate(
        scenario, progress=progress, log_path=partial, overwrite=True, offline=True, log_extras=add_plan
    )
    partial.replace(out)
    plan = made["plan"]
    if csv_path is not None:
        WritePlanCsv(plan, csv_path)
    return plan, result


def PartialPath(out: str | Path) -> Path:
    """Where ``sm-drake plan`` records its offline run before the plan is whole: ``out`` + ``.partial``."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def _plan_fields(plan: Plan) -> dict[str, str]:
    """What a plan file records about its plan, besides its samples and scenario."""
    return {
        "format": PLAN_FORMAT,
        "period_s": repr(plan.period),
        "samples": str(len(plan.t)),
        "joints": ",".join(plan.joints),
        "task_time_s": "" if plan.task_time is None else repr(plan.task_time),
        "passed": "true" if plan.passed else "false",
        "checks": json.dumps([check.__dict__ for check in plan.checks]),
    }


def PlanDigest(plan: Plan) -> str:
    """SHA-256 of everything a plan file says of its plan: the fields, the scenario, every sample.

    A file whose digest does not match was edited after ``sm-drake plan``
    wrote it (its recorded checks, its velocities): :func:`LoadPlan` refuses it.
    """
    digest = hashlib.sha256(json.dumps(_plan_fields(plan), sort_keys=True).encode())
    digest.update(DumpScenario(plan.scenario).encode())
    for samples in (plan.t, plan.lam, plan.q, plan.qdot_d):
        digest.update(np.ascontiguousarray(samples, dtype="<f8").tobytes())
    return digest.hexdigest()


def _plan_metadata(plan: Plan, role: str) -> dict[str, str]:
    return {
        **_plan_fields(plan),
        "role": role,  # "plan" in a plan file; "reference" in the log of its execution
        "sha256": PlanDigest(plan),
        "source": plan.source,
    }


PLAN_SCHEMA = {
    "title": "sm_drake.apps.plan",
    "description": "Sample k of an offline plan: q_k at t_k, qdot_d_k held over [t_k, t_k + T_R)",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "t_k, s"},
        "lambda": {"type": "number", "description": "the path parameter at t_k, rad"},
        "q": {"type": "array", "items": {"type": "number"}, "description": "q_k, rad"},
        "qdot_d": {"type": "array", "items": {"type": "number"}, "description": "qdot_d_k, rad/s"},
        "p": {"type": "array", "items": {"type": "number"}, "description": "the tcp at q_k, m"},
    },
}


def _WritePlanChannel(plan: Plan, context: foxglove.Context, writer, *, role: str) -> None:
    channel = foxglove.Channel(PLAN_TOPIC, schema=PLAN_SCHEMA, context=context)
    for t, lam, q, qdot_d, p in zip(plan.t, plan.lam, plan.q, plan.qdot_d, plan.p, strict=True):
        message = {
            "t": float(t),
            "lambda": float(lam),
            "q": q.tolist(),
            "qdot_d": qdot_d.tolist(),
            "p": p.tolist(),
        }
        channel.log(orjson.dumps(message), log_time=round(t * 1e9))
    writer.write_metadata("plan", _plan_metadata(plan, role))


def WritePlanCsv(plan: Plan, path: str | Path) -> None:
    """The plan as CSV: ``#`` header lines (format, scenario, checks), then t, q_i, qdot_d_i per sample.

    Written to a temporary name and renamed, so a reader never sees half a plan.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.StringIO()
    header = {
        **_plan_metadata(plan, "plan"),
        "scenario": plan.scenario.name,
        "robot": plan.scenario.robot.model,
        "scenario_yaml": DumpScenario(plan.scenario),
    }
    for key, value in header.items():
        buffer.write(f"# {key}: {json.dumps(value)}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["t", "lambda", *(f"q_{name}" for name in plan.joints), *(f"qdot_d_{name}" for name in plan.joints)]
    )
    for t, lam, q, qdot_d in zip(plan.t, plan.lam, plan.q, plan.qdot_d, strict=True):
        writer.writerow(
            [repr(float(t)), repr(float(lam)), *map(repr, q.tolist()), *map(repr, qdot_d.tolist())]
        )
    partial = PartialPath(path)
    partial.write_text(buffer.getvalue())
    partial.replace(path)


def LoadPlan(path: str | Path) -> Plan:
    """Reads a plan from its MCAP file or its CSV copy (by the suffix ``.csv``).

    Raises:
        PlanError: no such file, not a plan, or damaged (one line saying which).
    """
    path = Path(path)
    if not path.is_file():
        raise PlanError(f"no plan {path}")
    try:
        plan = _LoadCsv(path) if path.suffix.lower() == ".csv" else _LoadMcap(path)
    except PlanError:
        raise
    except Exception as error:  # csv, json, mcap and numpy raise many kinds; one line for the user
        raise PlanError(f"{path}: not a readable plan ({type(error).__name__}: {error})") from None
    plan.source = str(path)
    return plan


def _PlanFromParts(meta: dict[str, str], scenario: Scenario, t, lam, q, qdot_d, where: str) -> Plan:
    if meta.get("format") != PLAN_FORMAT:
        raise PlanError(
            f"{where}: not an sm-drake plan (format {meta.get('format')!r}, expected {PLAN_FORMAT!r})"
        )
    if meta.get("role", "plan") != "plan":
        raise PlanError(f"{where}: this is the log of a plan's execution, not a plan; load the plan itself")
    joints = tuple(meta["joints"].split(",")) if meta.get("joints") else ()
    t, lam, q, qdot_d = (np.asarray(a, dtype=float) for a in (t, lam, q, qdot_d))
    n = len(joints)
    if len(t) == 0 or lam.shape != t.shape or q.shape != (len(t), n) or qdot_d.shape != (len(t), n):
        raise PlanError(f"{where}: expected samples of {n} joints, got q {q.shape} and qdot_d {qdot_d.shape}")
    if not all(np.isfinite(a).all() for a in (t, lam, q, qdot_d)):
        raise PlanError(f"{where}: the plan holds non-finite numbers")
    period = float(meta["period_s"])
    if not np.allclose(np.diff(t), period, rtol=0, atol=1e-9) or abs(t[0]) > 1e-9:
        raise PlanError(f"{where}: the samples are not {period} s apart from t = 0")
    if period != scenario.joint_controller.period:
        raise PlanError(
            f"{where}: samples {period} s apart, but its scenario's joint_controller.period is "
            f"{scenario.joint_controller.period} s"
        )
    if "samples" in meta and int(meta["samples"]) != len(t):
        raise PlanError(
            f"{where}: {len(t)} samples of the {meta['samples']} it was written with (cut short?)"
        )
    checks = [PlanCheck(**check) for check in json.loads(meta.get("checks", "[]"))]
    task = meta.get("task_time_s", "")
    plan = Plan(
        scenario=scenario,
        t=t,
        lam=lam,
        q=q,
        qdot_d=qdot_d,
        p=np.full((len(t), 3), np.nan),
        period=period,
        joints=joints,
        task_time=float(task) if task else None,
        checks=checks,
    )
    if meta.get("sha256") != PlanDigest(plan):
        what = "has no sha256 digest" if "sha256" not in meta else "does not match its sha256 digest"
        raise PlanError(
            f"{where}: {what}: edited or made by another program; make it again with sm-drake plan"
        )
    return plan


def _LoadMcap(path: Path) -> Plan:
    try:
        log = ReadJsonLog(path, topics=[PLAN_TOPIC])
    except LogReadError as error:
        raise PlanError(str(error)) from None
    metadata = log.metadata
    if "plan" not in metadata or "scenario" not in metadata:
        raise PlanError(
            f"{path}: not a plan (no 'plan' metadata; an offline run that stopped early writes none)"
        )
    samples = log.messages.get(PLAN_TOPIC, [])
    t, lam, q, qdot_d, p = (
        [sample[key] for sample in samples] for key in ("t", "lambda", "q", "qdot_d", "p")
    )
    scenario = ParseScenario(metadata["scenario"]["yaml"], f"{path}: scenario")
    plan = _PlanFromParts(metadata["plan"], scenario, t, lam, q, qdot_d, str(path))
    plan.p = np.asarray(p, dtype=float).reshape(len(plan.t), 3)
    return plan


def _LoadCsv(path: Path) -> Plan:
    meta: dict[str, str] = {}
    body = []
    with open(path, newline="") as f:
        for line in f:
            if line.startswith("#"):
                key, sep, value = line[1:].partition(":")
                if sep:
                    meta[key.strip()] = json.loads(value)
            else:
                body.append(line)
    if "scenario_yaml" not in meta:
        raise PlanError(f"{path}: not a plan (no '# scenario_yaml:' header line)")
    rows = list(csv.reader(body))
    header, data = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    n = (len(header) - 2) // 2
    scenario = ParseScenario(meta["scenario_yaml"], f"{path}: scenario")
    q, qdot_d = data[:, 2 : 2 + n], data[:, 2 + n :]
    plan = _PlanFromParts(meta, scenario, data[:, 0], data[:, 1], q, qdot_d, str(path))
    # The CSV holds no tcp positions: computed once, from the plan's own robot model.
    plan.p = _tcp_positions(MakeKinematics(scenario, *MakePlant(scenario.robot.model)), plan.q)
    return plan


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
    if speeds and not plan.scenario.speed_auto_regulation.saturate_commands:
        return (
            "; saturating the commands keeps the speeds within their limits: "
            "sm-drake plan --set speed_auto_regulation.saturate_commands=true"
        )
    return ""


@dataclass
class PlanComparison:
    """An execution against its plan, sample by sample.

    Hybrid: each plan sample after the initial transient is matched with the
    execution where lambda is the same (the same point of the path), so a
    slower execution is a time difference, not a deviation (during the
    transient lambda hardly moves, so it matches nothing). Open loop: every
    sample, matched at the same time (it has no lambda).
    """

    mode: str  # "hybrid" or "open loop"
    samples: int  # plan samples compared (those the execution reached)
    after: float  # s, only plan samples after this time are compared
    tcp_deviation: float  # max |p - p_plan|, m
    tcp_deviation_t: float  # s, the plan's time of it
    tcp_deviation_rms: float  # m
    joint_deviation: float  # max |q_i - q_plan_i|, rad
    joint_deviation_joint: int  # 1-based
    joint_deviation_t: float  # s, the plan's time of it
    plan_task_time: float | None  # s
    task_time: float | None  # s, the execution's (None for open loop: it has no lambda)

    def format(self) -> str:
        matched = "at equal lambda" if self.mode == "hybrid" else "at equal time"
        if self.after > 0:
            matched += f", after {self.after:g} s"
        lines = [
            f"  plan vs execution ({self.mode}, {self.samples} samples {matched}): largest tcp deviation "
            f"{self.tcp_deviation * 1e3:.2f} mm at t = {self.tcp_deviation_t:.3f} s "
            f"(RMS {self.tcp_deviation_rms * 1e3:.2f} mm)",
            f"  largest joint deviation {self.joint_deviation:.4f} rad, joint {self.joint_deviation_joint} "
            f"at t = {self.joint_deviation_t:.3f} s",
        ]
        if self.task_time is not None and self.plan_task_time is not None:
            lines.append(
                f"  task time: {self.task_time:.3f} s executed, {self.plan_task_time:.3f} s planned "
                f"({self.task_time - self.plan_task_time:+.3f} s)"
            )
        return "\n".join(lines)


def ComparePlan(
    plan: Plan, t: np.ndarray, q: np.ndarray, kinematics, *, lam=None, task_time=None, after: float = 0.0
) -> PlanComparison:
    """Compares an execution (joint positions ``q`` at times ``t``) with ``plan``.

    With ``lam`` (the execution's lambda at ``t``), samples are matched at
    equal lambda, interpolating between the execution's ticks; without it, at
    equal time. Only the plan's samples later than ``after`` are compared.
    """
    plan = _Later(plan, after)
    if lam is None:
        index = np.minimum(np.searchsorted(t, plan.t - 1e-9), len(t) - 1)
        reached = np.abs(t[index] - plan.t) < 1e-9
        executed_q = q[index[reached]]
    else:
        lam = np.maximum.accumulate(np.asarray(lam, dtype=float))
        # Past the first samples (lambda still at its start), the first tick at or past lambda_k.
        upper = np.searchsorted(lam, plan.lam, side="left")
        reached = upper < len(lam)
        upper = np.maximum(upper[reached], 1)
        before = upper - 1
        span = lam[upper] - lam[before]
        w = np.where(span > 0, (plan.lam[reached] - lam[before]) / np.where(span > 0, span, 1.0), 1.0)
        w = np.clip(w, 0.0, 1.0)[:, None]
        executed_q = (1 - w) * q[before] + w * q[upper]
    if not reached.any():
        raise PlanError(
            f"the execution reached none of the plan's samples after {after:g} s: nothing to compare"
        )
    planned_q = plan.q[reached]
    dq = np.abs(executed_q - planned_q)
    k, j = np.unravel_index(int(np.argmax(dq)), dq.shape)
    dp = np.linalg.norm(_tcp_positions(kinematics, executed_q) - plan.p[reached], axis=1)
    worst = int(np.argmax(dp))
    times = plan.t[reached]
    return PlanComparison(
        mode="open loop" if lam is None else "hybrid",
        samples=int(reached.sum()),
        after=after,
        tcp_deviation=float(dp[worst]),
        tcp_deviation_t=float(times[worst]),
        tcp_deviation_rms=float(math.sqrt(np.mean(dp**2))),
        joint_deviation=float(dq[k, j]),
        joint_deviation_joint=int(j) + 1,
        joint_deviation_t=float(times[k]),
        plan_task_time=plan.task_time,
        task_time=task_time,
    )


def _Later(plan: Plan, after: float) -> Plan:
    """The samples of ``plan`` later than ``after`` (all of them when after <= 0)."""
    keep = plan.t > after if after > 0 else np.ones(len(plan.t), dtype=bool)
    if not keep.any():
        raise PlanError(f"plan {plan.source} ends at {plan.t[-1]:.3f} s, before {after:g} s")
    parts = {name: getattr(plan, name)[keep] for name in ("t", "lam", "q", "qdot_d", "p")}
    return dataclasses.replace(plan, **parts)


def ExecuteHybrid(
    plan: Plan, scenario: Scenario, *, log_path=None, overwrite: bool = False, progress=None, meshcat=None
) -> tuple[SimulationResult, PlanComparison]:
    """Section 6's hybrid execution: a checked plan, then the scheme online on the plant.

    The scheme runs as in an online run (it corrects the initial error and
    the model's errors); the plan is its reference: the log gets the plan's
    ``/plan`` channel, the comparison says how far the execution went from it.

    Raises:
        PlanError: the plan is for another scenario or failed its check (nothing is run or written).
    """
    RequireMatchingScenario(plan, scenario)
    RequirePassed(plan)
    transient = scenario.simulation.transient
    if plan.t[-1] <= transient:
        raise PlanError(
            f"plan {plan.source} ends at {plan.t[-1]:.3f} s, within the {transient:g} s transient"
        )

    def add_plan(result, context, writer):
        _WritePlanChannel(plan, context, writer, role="reference")

    result = simulate(
        scenario,
        progress=progress,
        log_path=log_path,
        overwrite=overwrite,
        meshcat=meshcat,
        log_extras=add_plan,
    )
    comparison = ComparePlan(
        plan,
        result.t,
        result.q,
        result.handles.kinematics,
        lam=result.signals["path_source"]["lambda"],
        task_time=result.task_time,
        after=scenario.simulation.transient,
    )
    return result, comparison


@dataclass
class ReplayResult:
    """An open-loop replay: the plant's state at every T_R instant."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    comparison: PlanComparison
    wall_time: float


def ReplayOpenLoop(
    plan: Plan, scenario: Scenario, *, log_path=None, overwrite: bool = False, progress=None
) -> ReplayResult:
    """Sends the plan's qdot_d to the joint controller on the plant, with no scheme in the loop.

    The plant and joint controller are the online run's (``scenario.perturbation``
    included). With ``log_path``, the MCAP log has ``/plan_player``,
    ``/joint_controller``, ``/robot`` (every T_R) and ``/plan``. ``progress(t, t_end)``
    is called every 0.1 s of simulated time.

    Raises:
        ScenarioError: a bad scenario value (nothing is run or written).
        PlanError: the plan is for another scenario (nothing is run or written).
        NonFiniteError: the robot's state stopped being finite.
    """
    ValidateScenario(scenario)
    RequireMatchingScenario(plan, scenario)
    if log_path is not None:
        CheckLogPath(log_path, overwrite=overwrite)
    builder = DiagramBuilder()
    try:
        plant, robot, _, joints = AddPlantAndJointController(builder, scenario)
    except ValueError as error:  # the joint controller refused a scenario value
        raise ScenarioError(f"scenario {scenario.name!r}: {error}") from None
    player = builder.AddNamedSystem("plan_player", PlanPlayer(plan.q, plan.qdot_d, period=plan.period))
    builder.Connect(player.GetOutputPort("qdot_d"), joints.GetInputPort("qdot_d"))
    state = plant.get_state_output_port(robot)
    nq, nv = plant.num_positions(robot), plant.num_velocities(robot)
    context_foxglove = foxglove.Context() if log_path is not None else None
    if log_path is None:
        log = LogVectorOutput(state, builder, publish_period=plan.period)
    else:
        layouts = {"plan_player": player.signal_layout, "joint_controller": joints.signal_layout}
        mcap = builder.AddNamedSystem(
            "mcap_log", McapLogger(context_foxglove, layouts, robot_layout(nq, nv), period=plan.period)
        )
        builder.Connect(player.GetOutputPort("signals"), mcap.GetInputPort("plan_player"))
        builder.Connect(joints.GetOutputPort("signals"), mcap.GetInputPort("joint_controller"))
        builder.Connect(state, mcap.GetInputPort("robot"))
    diagram = builder.Build()
    kinematics = MakeKinematics(scenario, joints.plant, joints.instance)
    end = float(plan.t[-1]) + 0.5 * plan.period  # past the last sample, so it is recorded

    def set_state(root_context):
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(plant_context, robot, plan.q[0])
        plant.SetVelocities(plant_context, robot, np.asarray(scenario.robot.qdot0, dtype=float))

    def run(on_chunk=None):
        def report(t, value, context):
            if on_chunk is not None:
                on_chunk(t)
            if progress is not None:
                progress(t, end)

        return RunDiagram(
            diagram,
            state,
            scenario,
            set_state=set_state,
            end=end,
            value=lambda c: c.get_time(),
            on_chunk=report,
            tick=plan.period,
        )

    if log_path is None:
        context, wall = run()
        found = log.FindLog(context)
        t, x = found.sample_times().copy(), found.data().T.copy()
    else:
        with RunLog(
            log_path, context_foxglove, mcap, {}, DumpScenario(scenario), overwrite=overwrite
        ) as run_log:
            flushed = [0.0]

            def flush(t):
                if t >= flushed[0] + FLUSH_INTERVAL_S - 1e-9:
                    run_log.Flush()  # a killed replay loses at most FLUSH_INTERVAL_S
                    flushed[0] = t

            context, wall = run(flush)
            t, rows = mcap.Recorded()
            x = rows["robot"]
            _WritePlanChannel(plan, context_foxglove, run_log.writer, role="reference")
    comparison = ComparePlan(plan, t, x[:, :nq], kinematics)
    return ReplayResult(t=t, q=x[:, :nq], qdot=x[:, nq:], comparison=comparison, wall_time=wall)
