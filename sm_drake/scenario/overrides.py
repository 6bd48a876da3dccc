"""``--set key=value``: one field of a scenario overridden by its dotted name (:func:`apply_override`)."""

from __future__ import annotations

import copy
from dataclasses import fields, is_dataclass
from pathlib import Path

import yaml

from sm_drake.scenario.config import Scenario, ScenarioError
from sm_drake.scenario.parse import _LoadTyped, _MovedHint, _one_line
from sm_drake.scenario.waypoints import _ReadPathFile


def apply_override(scenario: Scenario, override: str) -> Scenario:
    """A copy of ``scenario`` with one ``dotted.key=value`` override applied (value parsed as YAML)."""
    scenario = copy.deepcopy(scenario)  # the caller's scenario stays as it was
    key, sep, value = override.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(
            f"override {override!r}: expected key=value, e.g. path_conditioning.amplitude=0.2"
        )
    if "\n" in value or "\r" in value:  # the value is one YAML value: a second line would set a second field
        raise ScenarioError(f"override {key.strip()!r}: a value of several lines; expected one line")
    parts = key.strip().split(".")
    # Walk to the dataclass that holds the last field.
    chain = [scenario]
    for part in parts[:-1]:
        chain.append(_child(chain[-1], part, key))
    parent, name = chain[-1], parts[-1]
    if not is_dataclass(parent) or name not in {f.name for f in fields(parent)}:
        raise ScenarioError(f"override {key!r}: unknown field {name!r}{_known(parent)}{_MovedHint(name)}")
    if is_dataclass(getattr(parent, name)) and not isinstance(_ParseValue(value, key), dict):
        section = key.strip()
        raise ScenarioError(
            f"override {key!r}: {section} is a section; set one of its fields ({section}.<field>=value)"
            f"{_known(getattr(parent, name))}"
        )
    replaced = _LoadTyped(
        f"override {key}={value}", schema=type(parent), data=f"{name}: {value}", defaults=parent
    )
    # Put the new object back up the chain.
    for holder, part in zip(reversed(chain[:-1]), reversed(parts[:-1]), strict=True):
        if isinstance(holder, list):
            holder[int(part)] = replaced
        else:
            setattr(holder, part, replaced)
        replaced = holder
    scenario = chain[0] if len(chain) > 1 else replaced
    if isinstance(scenario, Scenario):
        _ReadPathFile(scenario, Path.cwd())  # a file named on the command line: from the current folder
    return scenario


def _child(holder, part: str, key: str):
    if isinstance(holder, list):
        try:
            return holder[int(part)]
        except (ValueError, IndexError):
            raise ScenarioError(
                f"override {key!r}: {part!r} is not an index of a list of {len(holder)}"
            ) from None
    if is_dataclass(holder) and part in {f.name for f in fields(holder)}:
        return getattr(holder, part)
    raise ScenarioError(f"override {key!r}: unknown field {part!r}{_known(holder)}")


class _TagsAsMappings(yaml.SafeLoader):
    """YAML that reads a tagged value (``!Waypoints {...}``) as its plain mapping."""


_TagsAsMappings.add_multi_constructor("!", lambda loader, _, node: loader.construct_mapping(node))


def _ParseValue(value: str, key: str):
    try:
        return yaml.load(value, Loader=_TagsAsMappings)
    except yaml.YAMLError as error:
        raise ScenarioError(f"override {key!r}: {_one_line(error)}") from None


def _known(holder) -> str:
    if is_dataclass(holder):
        return f"; known: {', '.join(f.name for f in fields(holder))}"
    return ""
