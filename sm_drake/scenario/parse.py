"""A scenario's YAML text: read with Drake's ``yaml_load_typed`` into the dataclasses, every error in
one line (:func:`ParseScenario`), and written back (:func:`DumpScenario`)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from sm_drake.scenario.config import Scenario, ScenarioError

MAX_SCENARIO_BYTES = 1_000_000  # a scenario file or override: far more than any robot cell needs
# Fields of the limits section: an unknown-field error that names one (written under
# speed_auto_regulation, say) says where it belongs.
MOVED_TO_LIMITS = ("p_dot_max", "qdot_max", "saturate_commands")


def _MovedHint(text: str) -> str:
    moved = [name for name in MOVED_TO_LIMITS if re.search(rf"\b{name}\b", text)]
    if not moved:
        return ""
    return f"; {', '.join(moved)} moved to the limits section ({', '.join(f'limits.{n}' for n in moved)})"


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())


# robot.base_pose and robot.packages at their defaults, as yaml_dump_typed writes them: left out of
# a dump, so that a scenario that does not place its robot dumps (a log's metadata, a plan's digest)
# the text of one written without these fields.
_DEFAULT_ROBOT_PLACEMENT = (
    "  base_pose:\n    translation: [0.0, 0.0, 0.0]\n    rpy: [0.0, 0.0, 0.0]\n  packages: {}\n"
)


def DumpScenario(scenario: Scenario) -> str:
    """The scenario as YAML (loads back to an equal scenario).

    ``robot.base_pose`` and ``robot.packages`` are left out while at their
    defaults (the identity, none).
    """
    return yaml_dump_typed(scenario).replace(_DEFAULT_ROBOT_PLACEMENT, "", 1)


def ParseScenario(text: str, where: str = "scenario") -> Scenario:
    """A scenario from YAML text (what :func:`DumpScenario` wrote, or a file's contents).

    Raises:
        ScenarioError: the text is not a scenario; the message starts with ``where``.
    """
    return _LoadTyped(where, schema=Scenario, data=text, defaults=Scenario())


def _LoadTyped(where: str, **kwargs):
    """Drake's ``yaml_load_typed``; any error (YAML syntax, unknown field, wrong type, a key given
    twice, a text over :data:`MAX_SCENARIO_BYTES`) as one line."""
    try:
        text = kwargs["data"] if "data" in kwargs else _ReadBounded(Path(kwargs["filename"]), where)
        if len(text) > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"{where}: {len(text)} bytes; a scenario has at most {MAX_SCENARIO_BYTES}")
        _RejectDuplicateKeys(yaml.compose(text, Loader=yaml.SafeLoader), where)
        return yaml_load_typed(**kwargs)
    except (RuntimeError, ValueError, TypeError, AssertionError, yaml.YAMLError, UnicodeDecodeError) as error:
        if isinstance(error, ScenarioError):
            raise
        hint = _MovedHint(str(error)) if "unknown" in str(error) else ""
        raise ScenarioError(f"{where}: {_one_line(error)}{hint}") from None
    except AttributeError as error:  # Drake's loader, given a scalar or a list where a map goes
        given = _one_line(error).split()[0].strip("'")
        kind = {"int": "number", "float": "number", "str": "text", "bool": "boolean"}.get(given, given)
        raise ScenarioError(
            f"{where}: expected a map of name to value (robot.packages: name -> folder), not a {kind}"
        ) from None


def _ReadBounded(path: Path, where: str) -> str:
    """A scenario file's text, read no further than :data:`MAX_SCENARIO_BYTES` + 1 bytes (a 1 GB file is
    refused without reading it into memory)."""
    with open(path, "rb") as f:
        data = f.read(MAX_SCENARIO_BYTES + 1)
    if len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            f"{where}: over {MAX_SCENARIO_BYTES} bytes; a scenario has at most {MAX_SCENARIO_BYTES}"
        )
    return data.decode()


def _RejectDuplicateKeys(node, where: str, visited: set[int] | None = None) -> None:
    """A YAML mapping that gives a key twice is an error (YAML loaders keep the last silently).

    Each node is looked at once: an alias (``*name``) names a node already seen, so a text of
    aliases of aliases (a "billion laughs") is checked in time linear in its length.
    """
    visited = set() if visited is None else visited
    if id(node) in visited:
        return
    visited.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    raise ScenarioError(
                        f"{where}: line {key.start_mark.line + 1}: key {key.value!r} given twice"
                    )
                seen.add(key.value)
            _RejectDuplicateKeys(value, where, visited)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _RejectDuplicateKeys(item, where, visited)
