"""A plan's files: the offline run's MCAP log with a ``/plan`` channel and ``plan`` metadata, or a
CSV copy (docs/log.md gives both layouts), each with a SHA-256 of what it says (:func:`PlanDigest`);
:func:`LoadPlan` reads either back and refuses an edited one."""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
from pathlib import Path

import foxglove
import numpy as np
import orjson

from sm_drake.files import WriteWhole
from sm_drake.log.mcap_reader import LogReadError, ReadSignalLog
from sm_drake.plan.plan import Plan, PlanError, TcpPositions
from sm_drake.robot.plant import MakeKinematics, MakeRobotModel
from sm_drake.run.checks import PlanCheck
from sm_drake.scenario import DumpScenario, ParseScenario, Scenario

PLAN_FORMAT = "sm-drake plan 1"


PLAN_TOPIC = "/plan"


TCP_TOLERANCE = 1e-9  # m: a recorded tcp position and the forward kinematics of its q agree within it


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
    "title": "sm_drake.plan",  # the schema's name in plan files (docs/log.md), not a module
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


def WritePlanChannel(plan: Plan, context: foxglove.Context, writer, *, role: str, sink=None) -> None:
    """The plan's samples as the ``/plan`` channel and its ``plan`` metadata record.

    ``sink``: the run's :class:`~sm_drake.log.mcap_log.McapLogger`, for a plan given before its run
    (an execution's reference): each sample is written when the run reaches its time, so the file
    stays in time order. Without it (a plan made by its run) they are written now.
    """
    channel = foxglove.Channel(PLAN_TOPIC, schema=PLAN_SCHEMA, context=context)
    for t, lam, q, qdot_d, p in zip(plan.t, plan.lam, plan.q, plan.qdot_d, plan.p, strict=True):
        message = orjson.dumps(
            {"t": float(t), "lambda": float(lam), "q": q.tolist(), "qdot_d": qdot_d.tolist(), "p": p.tolist()}
        )
        log_time = round(t * 1e9)
        if sink is None:
            channel.log(message, log_time=log_time)
        else:
            sink.Later(log_time, functools.partial(channel.log, message, log_time=log_time))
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
    WriteWhole(path, buffer.getvalue())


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
        log = ReadSignalLog(path, topics=[PLAN_TOPIC])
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
    recorded = np.asarray(p, dtype=float)
    # The tcp positions are the forward kinematics of q, which the digest covers: they must be it.
    plan.p = TcpPositions(MakeKinematics(scenario.robot, *MakeRobotModel(scenario.robot)), plan.q)
    if recorded.shape != plan.p.shape or not np.allclose(recorded, plan.p, rtol=0, atol=TCP_TOLERANCE):
        raise PlanError(
            f"{path}: its tcp positions p are not those of its q (edited or made by another program); "
            "make it again with sm-drake plan"
        )
    plan.p = recorded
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
    plan.p = TcpPositions(MakeKinematics(scenario.robot, *MakeRobotModel(scenario.robot)), plan.q)
    return plan
