"""Checks a Foxglove layout against a real log (shared by the tests of the run's and the plan's layouts)."""

from __future__ import annotations

import json
import re
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def CheckLayout(name: str, log) -> int:
    """Asserts every plot path of tools/``name`` names a channel, field and index of ``log``.

    ``log`` is a :class:`sm_drake.apps.figures.Log`. Returns how many paths were checked.
    """
    layout = json.loads((TOOLS / name).read_text())
    panels = layout["configById"]
    assert any(key.startswith("3D!") for key in panels)
    assert panels["3D!sm_drake"]["topics"]["/scene"]["visible"]
    checked = 0
    for config in panels.values():
        for path in config.get("paths", []):
            match = re.fullmatch(r"(/\w+)\.(\w+)(?:\[(\d+)\])?", path["value"])
            assert match, path["value"]
            topic, field, index = match.groups()
            values = log.channels[topic][field]
            if index is not None:
                assert int(index) < values.shape[1], path["value"]
            checked += 1

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    return checked
