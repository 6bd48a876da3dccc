"""The scheme's log as one sink to add to any diagram: every block's signals, the robot's state, /tf and
/scene, and any vector port of your own.

::

    handles = AddTrackingControl(builder, scenario)
    log = AddTrackingLog(builder, handles, channels={"my_filter": (port, ["a", "b", "c"])})
    diagram = builder.Build()
    simulator = Simulator(diagram)
    with log.Open("logs/mine.mcap"):
        simulator.AdvanceTo(2.0)

The file is the one ``sm-drake run`` writes (docs/log.md), with your channels
beside the scheme's: Foxglove and ``sm-drake figures`` read it. A diagram of
several schemes (``AddTrackingControl(..., prefix="left/")``) logs each to a
file of its own, with the usual topics; the file's ``scheme`` record holds
the prefix.
"""

from __future__ import annotations

from dataclasses import dataclass

import foxglove

from sm_drake.log.foxglove_scene import AddSceneLogger, SceneLogger
from sm_drake.log.mcap_log import AddMcapLogger, McapLogger, RunLog, robot_layout
from sm_drake.scenario import DumpScenario


@dataclass
class TrackingLog:
    """The sinks :func:`AddTrackingLog` added, and what the file's metadata records."""

    context: foxglove.Context  # private to this log: the channels write to it alone
    sink: McapLogger
    scene: SceneLogger
    constraint_names: dict[str, tuple[str, ...]]
    scenario_yaml: str
    prefix: str = ""  # the scheme's (``handles.prefix``), recorded in the file's metadata

    def Open(self, path, *, overwrite: bool = False) -> RunLog:
        """Creates the file and writes the metadata; a context manager that closes it whatever happens.

        Raises:
            LogExistsError: ``path`` exists and ``overwrite`` is False.
        """
        return RunLog(
            path,
            self.context,
            self.sink,
            self.constraint_names,
            self.scenario_yaml,
            overwrite=overwrite,
            prefix=self.prefix,
        )

    def Recorded(self):
        """(tick times in s, channel name -> (ticks, size) rows) of everything logged so far."""
        return self.sink.Recorded()


def TrackingChannels(handles) -> dict:
    """The scheme's channels: each block's ``signals`` port (its layout) and the robot's state."""
    channels = {name: (block.GetOutputPort("signals"), None) for name, block in handles.blocks().items()}
    plant, robot = handles.plant, handles.robot
    channels["robot"] = (
        handles.loop.state_port(),
        robot_layout(plant.num_positions(robot), plant.num_velocities(robot)),
    )
    return channels


def AddTrackingLog(builder, handles, *, channels: dict | None = None, scene: bool = True) -> TrackingLog:
    """Adds the MCAP logger of a tracking diagram (``handles`` from ``AddTrackingControl``), every tick.

    Args:
        channels: more channels, name -> (a vector output port, its fields: a
            list of names, one per value, or of (name, size[, unit]) tuples,
            or a SignalLayout), logged as ``/<name>`` beside the scheme's.
        scene: also the /tf and /scene publisher for Foxglove's 3D panel.

    Its systems are named under the scheme's prefix (``<prefix>mcap_log``,
    ``<prefix>mcap_log_values``, ``<prefix>scene_log``), so each scheme of a
    diagram can have its log; the topics are the same whatever the prefix.

    Raises:
        ValueError: a channel's name is taken, or its fields do not cover its port.
    """
    ours = TrackingChannels(handles)
    taken = sorted(set(ours) & set(channels or {}))
    if taken:
        raise ValueError(f"channel names {taken} are the scheme's own; choose others")
    context = foxglove.Context()
    period = handles.scenario.simulation.algorithm_period
    prefix = handles.prefix
    sink = AddMcapLogger(
        builder, context, {**ours, **(channels or {})}, period=period, name=f"{prefix}mcap_log"
    )
    scene_logger = (
        AddSceneLogger(builder, handles, context, sink=sink, name=f"{prefix}scene_log") if scene else None
    )
    return TrackingLog(
        context, sink, scene_logger, handles.constraint_names(), DumpScenario(handles.scenario), prefix
    )
