"""Loading a scenario: a packaged one by name (``sm_drake/scenarios/``) or a file of yours, with
``key=value`` overrides (:func:`LoadScenario`).

A scenario for a robot other than the PUMA-560 gets the defaults its model
states for the fields its file and overrides leave out
(:func:`sm_drake.robot.defaults.ApplyRobotDefaults`): loading reads the model,
so it stands above :mod:`sm_drake.robot`, while what a scenario is
(:mod:`sm_drake.scenario`) stands below it.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from sm_drake.robot.defaults import ApplyRobotDefaults
from sm_drake.scenario import DEFAULT_SCENARIO, PUMA560_URL, Scenario, ScenarioError, apply_override
from sm_drake.scenario.parse import _LoadTyped
from sm_drake.scenario.waypoints import _ReadPathFile

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"


def scenario_path(name_or_path: str) -> Path:
    """The file of a packaged scenario name, or the path given."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        return candidate
    return SCENARIOS_DIR / f"{name_or_path}.yaml"


def available_scenarios() -> list[str]:
    return sorted(path.stem for path in SCENARIOS_DIR.glob("*.yaml"))


def LoadScenario(name_or_path: str = DEFAULT_SCENARIO, overrides: list[str] = ()) -> Scenario:
    """Loads a scenario by packaged name or path, then applies ``key=value`` overrides.

    Overrides use dotted field names (``path_conditioning.amplitude=0.2``,
    ``redundancy_resolution.constraints.0.K=0.05``); the value is YAML.

    Raises:
        ScenarioError: missing file, unknown or mistyped field, bad override.
    """
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ", ".join(available_scenarios())
        raise ScenarioError(f"no scenario {name_or_path!r}: not a file, nor one of: {known}")
    scenario = _LoadTyped(str(path), schema=Scenario, filename=str(path), defaults=Scenario())
    _ResolveRobotFiles(scenario, path.resolve().parent)
    _ReadPathFile(scenario, path.resolve().parent)
    written = WrittenFields(path.read_text())
    for override in overrides:
        scenario = apply_override(scenario, override)
        written |= _OverrideFields(override)
    if scenario.robot.model != PUMA560_URL:
        scenario = ApplyRobotDefaults(scenario, written, where=str(path))
    return scenario


def _ResolveRobotFiles(scenario: Scenario, base_dir: Path) -> None:
    """Makes ``robot.model`` (a path, not a ``package://`` URL) and the folders of ``robot.packages``
    absolute, a relative one taken as relative to ``base_dir`` (the scenario file's folder)."""
    robot = scenario.robot
    if not str(robot.model).startswith("package://") and not Path(robot.model).is_absolute():
        robot.model = os.path.normpath(base_dir / robot.model)
    robot.packages = {
        name: folder if Path(folder).is_absolute() else os.path.normpath(base_dir / folder)
        for name, folder in robot.packages.items()
    }


def WrittenFields(text: str) -> set[str]:
    """The dotted fields a scenario's YAML text writes (``robot.q0``, ``redundancy_resolution.constraints``,
    ``redundancy_resolution.constraints.0.points``, ...): what is not in it takes its default."""
    written: set[str] = set()
    visited: set[tuple[int, str]] = set()

    def walk(node, prefix: str) -> None:
        if (id(node), prefix) in visited:  # an alias seen at this place already
            return
        visited.add((id(node), prefix))
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                name = f"{prefix}{key.value}"
                written.add(name)
                walk(value, f"{name}.")
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, f"{prefix}{i}.")

    walk(yaml.compose(text, Loader=yaml.SafeLoader), "")
    return written


def _OverrideFields(override: str) -> set[str]:
    """The fields a ``key=value`` override writes: the key, every field above it, and those in its value."""
    key, _, value = override.partition("=")
    parts = key.strip().split(".")
    above = {".".join(parts[: i + 1]) for i in range(len(parts))}
    try:
        inner = WrittenFields(value)
    except yaml.YAMLError:
        inner = set()
    return above | {f"{key.strip()}.{name}" for name in inner}
