"""A run's checks: Section 6's planning stage, made on any run (:func:`CheckRun`).

``sm-drake run`` exits 6 when the task completed but a check failed; a plan
records the checks of the offline run that made it (:mod:`sm_drake.plan`).
"""

from __future__ import annotations

from dataclasses import dataclass

from sm_drake.run.metrics import CONSTRAINT_TOLERANCE, SPEED_TOLERANCE
from sm_drake.run.simulate import SimulationResult
from sm_drake.run.summary import RunSummary, summarize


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


def CheckRun(result: SimulationResult, summary: RunSummary | None = None) -> list[PlanCheck]:
    """The checks of Section 6's planning stage on a run (``summary``: its summary, if made already).

    Task completed; the workspace (PCA) and configuration (RRS) constraints
    held within :data:`CONSTRAINT_TOLERANCE`; the tcp and joint speeds within
    their limits + :data:`SPEED_TOLERANCE` after the transient. A trap stops
    the run before any check (:class:`~sm_drake.run.simulate.TrappedError`).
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
