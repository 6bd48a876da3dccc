"""Whether a plan may be executed: made for this robot and scenario (:func:`RequireMatchingScenario`),
and passed its check (:func:`RequirePassed`); Section 6's remedy when it did not (:func:`RemedyHint`)."""

from __future__ import annotations

from sm_drake.plan.plan import Plan, PlanError
from sm_drake.scenario import Scenario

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
