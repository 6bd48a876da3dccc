"""Offline execution, Section 6: the scheme against the integrator robot makes a checked plan.

:func:`MakePlan` runs the scenario with ``simulate(offline=True)``, samples
{t_k, q_k, qdot_d_k} at the command period T_R, checks it
(:func:`sm_drake.run.checks.CheckRun`) and writes the plan file: the offline
run's whole MCAP log plus a ``/plan`` channel (:mod:`sm_drake.plan.file`).
"""

from __future__ import annotations

from pathlib import Path

from sm_drake.files import CheckLogPath, NewPartial
from sm_drake.plan.file import WritePlanChannel, WritePlanCsv
from sm_drake.plan.plan import Plan, PlanFromRun
from sm_drake.run.simulate import SimulationResult, simulate
from sm_drake.scenario import Scenario


def MakePlan(
    scenario: Scenario,
    *,
    out: str | Path,
    csv_path: str | Path | None = None,
    overwrite: bool = False,
    progress=None,
    live=None,
    partial: Path | None = None,
) -> tuple[Plan, SimulationResult]:
    """Runs ``scenario`` offline and writes the plan to ``out`` (MCAP) and ``csv_path``.

    Neither file is touched if either exists and ``overwrite`` is False
    (:class:`~sm_drake.files.LogExistsError`), nor if the run does not end
    normally: the offline run records to ``partial`` (default: a new
    :func:`~sm_drake.files.NewPartial` beside ``out``), renamed to ``out`` once
    its plan is written. The plan is written whether or not it
    passes its check; a trapped or non-finite run raises as
    :func:`~sm_drake.run.simulate.simulate` does and leaves the partial log (valid
    up to the stop, without ``/plan``) for a look, and any earlier plan as it was.
    ``live``: a :class:`~sm_drake.log.live.LiveView` to stream the offline run to Foxglove.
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
        WritePlanChannel(plan, context, writer, role="plan")

    partial = Path(partial) if partial is not None else NewPartial(out)
    try:
        result = simulate(
            scenario,
            progress=progress,
            log_path=partial,
            overwrite=True,
            offline=True,
            log_extras=add_plan,
            live=live,
        )
    except BaseException:
        if partial.is_file() and partial.stat().st_size == 0:  # the run never began its log
            partial.unlink()
        raise
    partial.replace(out)
    plan = made["plan"]
    if csv_path is not None:
        WritePlanCsv(plan, csv_path)
    return plan, result
