"""Checks a Foxglove layout against a real log (shared by the tests of the run's and the plan's layouts)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

from foxglove import layouts

from sm_drake.log.mcap_reader import SignalLog

TOOLS = Path(__file__).resolve().parents[1] / "tools"

# The layout file the app exports and imports (Layouts, Import from file), and the panel title key it
# keeps in each panel's config.
FILE_KEYS = {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
PANEL_TITLE = "foxglovePanelTitle"


def _CamelCase(name: str) -> str:
    first, *rest = name.split("_")
    return first + "".join(part[:1].upper() + part[1:] for part in rest)


def _Keys(model) -> set[str]:
    """The keys Foxglove defines for a config (foxglove-sdk's typed layouts are generated from them)."""
    return {_CamelCase(f.name) for f in dataclasses.fields(model)}


PLOT_KEYS = _Keys(layouts.PlotConfig) | {PANEL_TITLE}
SERIES_KEYS = _Keys(layouts.PlotSeries)
THREE_DEE_KEYS = _Keys(layouts.ThreeDeeConfig) | {PANEL_TITLE}
SCENE_KEYS = _Keys(layouts.BaseRendererSceneSettings)
# and axisScale: the frames' axes as Studio 1.48 and Lichtblick size them (their FrameAxes settings), beside
# today's axisSize
TRANSFORMS_KEYS = _Keys(layouts.BaseRendererTransforms) | {"axisScale"}
CAMERA_KEYS = _Keys(layouts.ThreeDeeCameraState)


def _Sizes(log: SignalLog) -> dict[str, dict[str, int | None]]:
    sizes = {
        t: {f: (None if a.ndim == 1 else a.shape[1]) for f, a in c.items()} for t, c in log.channels.items()
    }
    for topic, messages in log.messages.items():
        sizes[topic] = {f: (len(v) if isinstance(v, list) else None) for f, v in messages[0].items()}
    return sizes


def CheckLayout(layout: dict | str, log: SignalLog) -> int:
    """Asserts every plot path of ``layout`` (a dict, or the name of a file in tools/) names a channel,
    field and index of ``log``, and that every key is one Foxglove's layout format defines.

    Returns how many paths were checked.
    """
    if isinstance(layout, str):
        layout = json.loads((TOOLS / layout).read_text())
    assert set(layout) == FILE_KEYS
    sizes = _Sizes(log)
    checked = 0
    for key, config in layout["configById"].items():
        kind = key.split("!")[0]
        assert config.get(PANEL_TITLE), f"{key} has no title"
        if kind == "3D":
            assert set(config) <= THREE_DEE_KEYS, set(config) - THREE_DEE_KEYS
            assert (
                set(config["scene"]) <= SCENE_KEYS and set(config["scene"]["transforms"]) <= TRANSFORMS_KEYS
            )
            assert set(config["cameraState"]) <= CAMERA_KEYS
            assert config["topics"]["/scene"]["visible"]
            continue
        assert kind == "Plot", key
        assert set(config) <= PLOT_KEYS, set(config) - PLOT_KEYS
        for path in config["paths"]:
            assert set(path) <= SERIES_KEYS, set(path) - SERIES_KEYS
            assert path.get("label"), path
            match = re.fullmatch(r"(/\w+)\.(\w+)(?:\[(\d+)\])?", path["value"])
            assert match, path["value"]
            topic, field, index = match.groups()
            size = sizes[topic][field]
            assert (index is None) == (size is None), path["value"]
            if index is not None:
                assert int(index) < size, path["value"]
            checked += 1

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
    return checked
