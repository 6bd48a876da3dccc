"""A Foxglove layout made from a log's own channels and metadata.

:func:`LayoutOf` reads what a log holds (its channels and their fields'
sizes, the constraint names of the ``constraints`` record, the units in each
channel's metadata) and lays out a 3D panel (if the log has /tf or /scene)
beside plots like the paper's figures, each titled with its units and each
series labelled (a constraint's name, x/y/z, a joint's): every message path
resolves in the log it was made from, whatever the robot, the constraints or
the kind of run. Panels and their settings are foxglove-sdk's typed layout
classes (``foxglove.layouts``, Foxglove's own definitions of the keys), written
in the layout file format the app imports (*Layouts* → *Import from file*):
``configById`` (each panel's config, its title as ``foxglovePanelTitle``) and
a ``layout`` tree of splits.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from foxglove import layouts

from sm_drake.log.mcap_reader import SignalLog

XYZ = ("x", "y", "z")
# The channels the plots above draw from (or leave out on purpose); any other gets a plot of its own.
SCHEME_TOPICS = {
    f"/{name}"
    for name in (
        "path_source", "speed_auto_regulation", "path_conditioning", "kinematic_controller",
        "redundancy_resolution", "joint_controller", "sensor_hold", "spray_gun", "kinematic_robot",
        "robot", "plan", "plan_player", "robot_description",
    )
}  # fmt: skip
MAX_SERIES = 24  # in one plot of a channel of yours
AXIS_LENGTH_M = 0.1  # the frames' axes in the 3D panel
STUDIO_AXIS_LENGTH_M = 0.2  # Studio 1.48's axes at axisScale 1 (its Axis.ts: shaft 0.154 + head 0.046)


@dataclass
class _Plot:
    key: str  # the panel's id after "Plot!"
    title: str
    series: list[tuple[str, str]]  # (message path, label)


def _Camera() -> layouts.ThreeDeeCameraState:
    return layouts.ThreeDeeCameraState(
        distance=2.6, perspective=True, phi=60.0, theta_offset=45.0, target_offset=(0.4, -0.15, 0.0)
    )


def _ThreeDee() -> layouts.ThreeDeeConfig:
    return layouts.ThreeDeeConfig(
        follow_tf="world",
        follow_mode="follow-pose",
        scene=layouts.BaseRendererSceneSettings(
            enable_stats=False,
            background_color="#f4f4f4",
            transforms=layouts.BaseRendererTransforms(show_label=False, axis_size=AXIS_LENGTH_M),
        ),
        camera_state=_Camera(),
        topics={
            topic: layouts.BaseRendererSceneUpdateTopicSettings(visible=True)
            for topic in ("/scene", "/scene/static")
        },
    )


def _ThreeDeePanel() -> dict:
    """The 3D panel's config in the keys of today's app and of Studio 1.48 and Lichtblick alike: the
    frames' axes sized by ``axisSize`` (m) and ``axisScale`` (a factor of their 0.2 m default); the
    robot's URDF (/robot_description) logged but hidden: /scene/static draws the robot already."""
    config = _Config(_ThreeDee())
    config["scene"]["transforms"]["axisScale"] = AXIS_LENGTH_M / STUDIO_AXIS_LENGTH_M
    config["topics"]["/robot_description"] = {"visible": False}
    return config


def _PlotConfig(plot: _Plot) -> layouts.PlotConfig:
    return layouts.PlotConfig(
        paths=[
            layouts.PlotSeries(value=path, label=label, enabled=True, timestamp_method="receiveTime")
            for path, label in plot.series
        ],
        show_legend=True,
        legend_display="top",
        show_x_axis_labels=True,
        show_y_axis_labels=True,
        is_synced=True,
        x_axis_val="timestamp",
    )


class _Fields:
    """What one log holds: topic -> field -> size (None: a scalar), and the fields' units."""

    def __init__(self, log: SignalLog):
        self.sizes: dict[str, dict[str, int | None]] = {}
        for topic, fields in log.channels.items():
            self.sizes[topic] = {name: (None if a.ndim == 1 else a.shape[1]) for name, a in fields.items()}
        for topic, messages in log.messages.items():
            if messages:
                first = messages[0]
                self.sizes[topic] = {
                    name: (len(value) if isinstance(value, list) else None) for name, value in first.items()
                }
        self.units = log.units
        constraints = log.metadata.get("constraints", {})
        self.names = {block: names.split(",") if names else [] for block, names in constraints.items()}

    def has(self, topic: str, field: str) -> bool:
        return field in self.sizes.get(topic, {})

    def unit(self, topic: str, field: str) -> str:
        return self.units.get(topic, {}).get(field, "")

    def elements(self, topic: str, field: str, labels=None, prefix: str = "") -> list[tuple[str, str]]:
        """Every element of a field as (path, label): scalars as they are, vectors by index."""
        size = self.sizes[topic][field]
        if size is None:
            return [(f"{topic}.{field}", prefix or field)]
        labels = (
            list(labels) if labels is not None and len(labels) == size else [str(i + 1) for i in range(size)]
        )
        return [(f"{topic}.{field}[{i}]", f"{prefix or field} {labels[i]}") for i in range(size)]


def _Title(text: str, unit: str) -> str:
    return f"{text} [{unit}]" if unit and unit != "1" else text


def _Plots(f: _Fields) -> list[_Plot]:
    """The plots of the paper's figures (and of a plan against its execution) the log can fill."""
    plots: list[_Plot] = []

    def add(key: str, title: str, series: list[tuple[str, str]]) -> None:
        plots.append(_Plot(key, title, series))

    saa, pca, rrs = "/speed_auto_regulation", "/path_conditioning", "/redundancy_resolution"
    kc, plan, robot = "/kinematic_controller", "/plan", "/robot"
    if saa in f.sizes:
        series = []
        for g in (name.lower() for name in f.names.get("speed_auto_regulation", [])):
            if f.has(saa, f"f_{g}"):
                series += f.elements(saa, f"f_{g}", prefix=f"f_{g.upper()}")
        if f.has(saa, "lambda_dot"):
            series += f.elements(saa, "lambda_dot", prefix="lambda_dot [1/s]")
        add("saa", "Speed auto-regulation (Fig. 11): the filters f_g [1] and lambda_dot", series)
    if f.has(pca, "active"):
        series = f.elements(pca, "active", f.names.get("path_conditioning"), prefix="active")
        if f.has(pca, "f_pc"):
            series += f.elements(pca, "f_pc", XYZ, prefix="f_PC")
        add("pca", "Path conditioning (Fig. 7): active planes [1], f_PC [m]", series)
    if f.has(rrs, "active"):
        names = f.names.get("redundancy_resolution")
        add(
            "rrs_active",
            "Redundancy resolution (Fig. 9): active constraints [1]",
            f.elements(rrs, "active", names),
        )
    if f.has(rrs, "f_rr"):
        title = _Title("Redundancy resolution: the null-space term f_RR per task joint", f.unit(rrs, "f_rr"))
        add("rrs_f", title, f.elements(rrs, "f_rr", prefix="f_RR"))
    if f.has(kc, "e_p"):
        add("e_p", _Title("Tracking error e_p", f.unit(kc, "e_p")), f.elements(kc, "e_p", XYZ))
    if f.has(plan, "p") and f.has(kc, "p"):
        series = f.elements(plan, "p", XYZ, prefix="plan p") + f.elements(kc, "p", XYZ, prefix="executed p")
        add("tcp", "The tcp: plan against execution [m]", series)
    if f.has(plan, "lambda") and f.has("/path_source", "lambda"):
        add(
            "lambda",
            "lambda: plan against execution [1]",
            [(f"{plan}.lambda", "plan"), ("/path_source.lambda", "executed")],
        )
    if f.has(plan, "qdot_d"):
        add("plan_qdot", "Joint velocities of the plan, qdot_d [rad/s]", f.elements(plan, "qdot_d"))
    if f.has("/plan_player", "qdot_d"):
        title = _Title("Joint velocities replayed, qdot_d", f.unit("/plan_player", "qdot_d"))
        add("replayed_qdot", title, f.elements("/plan_player", "qdot_d"))
    if f.has(robot, "qdot"):
        add("qdot", _Title("Joint speeds (Fig. 12c): qdot", f.unit(robot, "qdot")), f.elements(robot, "qdot"))
    for topic in sorted(set(f.sizes) - SCHEME_TOPICS):  # a channel of yours: all of it, in one plot
        series = [element for field in f.sizes[topic] for element in f.elements(topic, field)]
        units = {f.unit(topic, field) for field in f.sizes[topic]} - {""}
        title = _Title(topic, units.pop()) if len(units) == 1 else topic
        if len(series) > MAX_SERIES:
            title += f" (the first {MAX_SERIES} of {len(series)} values)"
        add(f"channel{topic.replace('/', '_')}", title, series[:MAX_SERIES])
    return plots


def _Tree(ids: list[str], direction: str):
    """A balanced tree of splits over ``ids``, alternating direction."""
    if len(ids) == 1:
        return ids[0]
    half = (len(ids) + 1) // 2
    other = "row" if direction == "column" else "column"
    return {
        "direction": direction,
        "first": _Tree(ids[:half], other),
        "second": _Tree(ids[half:], other),
        "splitPercentage": 100.0 * half / len(ids),
    }


def _Config(model) -> dict:
    """A typed foxglove-sdk config as the JSON the app stores (camelCase keys, unset ones left out)."""
    return json.loads(model.to_json())


def LayoutOf(log: SignalLog) -> dict:
    """The Foxglove layout of ``log`` (see the module's docstring), as JSON-ready data."""
    fields = _Fields(log)
    configs: dict[str, dict] = {}
    plots = [plot for plot in _Plots(fields) if plot.series]
    for plot in plots:
        configs[f"Plot!{plot.key}"] = {**_Config(_PlotConfig(plot)), "foxglovePanelTitle": plot.title}
    ids = list(configs)
    tree = _Tree(ids, "column") if ids else None
    if log.has_scene:
        configs["3D!sm_drake"] = {
            **_ThreeDeePanel(),
            "foxglovePanelTitle": "The robot, its paths and the planes",
        }
        tree = (
            {"direction": "row", "first": "3D!sm_drake", "second": tree, "splitPercentage": 45.0}
            if tree
            else "3D!sm_drake"
        )
    return {
        "configById": configs,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": tree,
    }
