"""Run a scenario: ``simulate(scenario)`` returns every signal of every tick.

The run starts the robot at the scenario's q0 and ends at the tick where
lambda reaches lambda_end (the Main Loop's ``while lambda < lambda_end``) or
at ``simulation.duration_max``, whichever comes first.

:func:`RunDiagram` is the one loop of the package's runs in Drake's Simulator
(online, hybrid, open-loop and baseline runs, and offline ones when asked):
it steps the simulator 0.1 s (at most 200 ticks) at a time on whole ticks,
reports progress, flushes the log, watches for a non-finite state and
records Meshcat. An offline run needs no Simulator: by default it is the
Main Loop's (:mod:`sm_drake.run.main_loop`), the same result bit for bit.
:func:`MakeTrackingDiagram` is the scheme with the sinks a run records with.
"""

from __future__ import annotations

import contextlib
import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import foxglove
import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from sm_drake.diagram import AddTrackingControl, TrackingHandles, ValidateScenario
from sm_drake.files import CheckLogPath
from sm_drake.log.live import LiveServer, LiveView, ServeLive
from sm_drake.log.mcap_log import McapLogger, RunLog
from sm_drake.log.meshcat import AddMeshcat
from sm_drake.log.tracking_log import AddTrackingLog, TrackingChannels, TrackingLog
from sm_drake.run.main_loop import MainLoopFits, RunMainLoop
from sm_drake.run.result import (
    FLUSH_INTERVAL_S,
    PROGRESS_INTERVAL_S,
    STEP_TICKS,
    TRAP_PROGRESS,
    FirstNonFinite,
    IntegrationError,
    MakeResult,
    NonFiniteError,
    SimulationResult,
    TrappedError,
    Watch,
)
from sm_drake.scenario import PlantSimulatorConfig, Scenario

__all__ = [
    "FLUSH_INTERVAL_S",
    "PROGRESS_INTERVAL_S",
    "STEP_TICKS",
    "TRAP_PROGRESS",
    "IntegrationError",
    "MakeTrackingDiagram",
    "NonFiniteError",
    "RunDiagram",
    "RunToLambdaEnd",
    "RunUntil",
    "SimulationResult",
    "TrappedError",
    "simulate",
]

ENGINES = ("auto", "simulator", "main_loop")  # how simulate runs the ticks


@dataclass
class Sinks:
    """What records a tracking diagram's run: Drake's VectorLogSinks, or the MCAP log's sink (which
    keeps the rows it writes), and Meshcat."""

    loggers: dict[str, VectorLogSink] | None = None  # block name (and "robot") -> its log
    log: TrackingLog | None = None
    meshcat: MeshcatVisualizer | None = None

    def Rows(self, context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(tick times in s, block name (and "robot") -> (ticks, size) rows) recorded in ``context``."""
        if self.log is not None:
            return self.log.Recorded()
        logs = {name: logger.FindLog(context) for name, logger in self.loggers.items()}
        t = logs["path_source"].sample_times().copy()
        return t, {name: log.data().T.copy() for name, log in logs.items()}


def MakeTrackingDiagram(
    scenario: Scenario, *, log: bool = False, meshcat: Meshcat | None = None, offline: bool = False
) -> tuple[Diagram, TrackingHandles, Sinks]:
    """The whole diagram of Fig. 1, recording every block's signals and the robot's state every tick.

    Without ``log`` they go to Drake's in-memory ``VectorLogSink``; with it,
    to the MCAP sinks (:func:`sm_drake.log.tracking_log.AddTrackingLog`: the
    signals, /tf and /scene), whose file :meth:`TrackingLog.Open` creates. A
    periodic log at t_k sees the diagram before the discrete updates at t_k:
    exactly the values the Main Loop computes at tick k. With ``meshcat``, the
    robot is also drawn in Drake's Meshcat (online only). ``offline``: the
    robot is Section 6's integrator.
    """
    if offline and meshcat is not None:
        raise ValueError("Meshcat draws the simulated plant; an offline run has none")
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, offline=offline)
    sinks = Sinks()
    if log:
        sinks.log = AddTrackingLog(builder, handles)
    else:
        T = scenario.simulation.algorithm_period
        sinks.loggers = {}
        for name, (port, _) in TrackingChannels(handles).items():
            logger = LogVectorOutput(port, builder, publish_period=T)
            logger.set_name(f"log_{name}")
            sinks.loggers[name] = logger
    if meshcat is not None:
        sinks.meshcat = AddMeshcat(builder, handles, meshcat, tick=scenario.simulation.algorithm_period)
    diagram = builder.Build()
    diagram.set_name("tracking")
    return diagram, handles, sinks


def simulate(
    scenario: Scenario,
    *,
    progress: Callable[[float, float], None] | None = None,
    log_path: str | Path | None = None,
    overwrite: bool = False,
    meshcat=None,
    offline: bool = False,
    log_opened: Callable[[foxglove.Context, object, McapLogger], None] | None = None,
    log_extras: Callable[[SimulationResult, foxglove.Context, object], None] | None = None,
    live: LiveView | None = None,
    engine: str = "auto",
) -> SimulationResult:
    """Runs ``scenario`` to the end of its path (or ``duration_max``).

    Args:
        scenario: what to run.
        progress: called as ``progress(t, lambda)`` every 0.1 s of simulated time.
        log_path: if given, every signal of every tick is also written to
            this MCAP file (docs/log.md); it is closed whatever happens.
        overwrite: replace an existing ``log_path``; otherwise an existing
            file is an error (:class:`~sm_drake.files.LogExistsError`)
            raised before anything runs.
        meshcat: a ``pydrake.geometry.Meshcat`` to draw the run in (live,
            and recorded for ``meshcat.StaticHtml()`` after the run).
        offline: run against Section 6's integrator robot instead of the
            plant (:mod:`sm_drake.plan` makes plans this way).
        log_opened: called as ``log_opened(mcap_context, writer, sink)``
            once the log is open, before the run, to add channels or
            metadata known before it (a channel's messages handed to
            ``sink.Later``, the run's :class:`~sm_drake.log.mcap_log.McapLogger`,
            are written in time order with the run's).
        log_extras: called as ``log_extras(result, mcap_context, writer)``
            after a run that ended normally, before the log is closed, to
            add channels or metadata made from it (written after the run's).
        live: stream every channel of the log to the Foxglove app while the
            run goes (:mod:`sm_drake.log.live`), with or without a file.
        engine: what runs the ticks: ``"simulator"``, Drake's Simulator over
            the diagram; ``"main_loop"``, the offline scheme's blocks called in
            one loop without the Simulator's dispatch
            (:func:`sm_drake.run.main_loop.RunMainLoop`: the same result and
            log, bit for bit, the ticks about 180 times sooner on the case
            study); ``"auto"``, the Main Loop where it fits (offline, not
            live) and the Simulator elsewhere.

    Raises:
        ScenarioError: a bad scenario value, before anything is written.
        LogExistsError: ``log_path`` exists and ``overwrite`` is False.
        NonFiniteError: a NaN or infinity stopped the run (the log is valid up to it).
        IntegrationError: Drake's integrator gave up (the log is valid up to it).
        TrappedError: lambda stood still for ``simulation.trap_time`` with constraints active (the log
            is valid); still with none active (slow to start, say), the run goes on.
        LiveViewError: ``live``'s server could not start (nothing is written).

    Warns:
        ScenarioWarning: q0 outside the model's joint limits.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    ValidateScenario(scenario)  # what needs no model, before the log's path: bad input is said first
    if log_path is not None:
        CheckLogPath(log_path, overwrite=overwrite)
    diagram, handles, sinks = MakeTrackingDiagram(
        scenario, log=log_path is not None or live is not None, meshcat=meshcat, offline=offline
    )
    main_loop = engine != "simulator" and live is None and MainLoopFits(handles)
    if engine == "main_loop" and not main_loop:
        raise ValueError("the Main Loop runs an offline scenario, not watched live, its scene on ticks")
    with contextlib.ExitStack() as stack:
        server = None
        if live is not None:
            server = ServeLive(stack, live, sinks.log.context, sinks.log.sink, file=log_path is not None)
        # The file is created only once the diagram is built.
        log = stack.enter_context(sinks.log.Open(log_path, overwrite=overwrite)) if log_path else None
        if log is not None and log_opened is not None:
            log_opened(sinks.log.context, log.writer, sinks.log.sink)
        if main_loop:
            logged = sinks.log if log is not None else None
            result = RunMainLoop(
                scenario, progress=progress, diagram=diagram, handles=handles, log=logged, run_log=log
            )
        else:
            result = _run(scenario, diagram, handles, sinks, progress, log, server)
        if log is not None and log_extras is not None:
            sinks.log.sink.WritePending(everything=True)  # the run's messages first: then the extras'
            log_extras(result, sinks.log.context, log.writer)
        return result


def RunToLambdaEnd(diagram, loop, scenario: Scenario, on_chunk=None, diagnose=None, **run):
    """Simulates ``diagram`` from the scenario's q0 until lambda reaches its end or duration_max.

    ``loop`` is the diagram's :class:`~sm_drake.robot_loop.RobotLoop` (or the
    :class:`~sm_drake.diagram.TrackingHandles`, which hold one);
    ``on_chunk(t, lambda, context)`` is called every 0.1 s of simulated time;
    ``run`` goes on to :func:`RunDiagram` (``log``, ``meshcat``, ``live``).
    It takes the scheme by its handles, never a system by its name: in a
    diagram of several prefixed schemes it runs them all, and sets the
    initial state and watches lambda and the state of ``loop``'s alone.
    Returns (the simulator's root context, wall time in s); raises as :func:`RunDiagram`.
    """
    loop = getattr(loop, "loop", loop)
    path_source = loop.path_source

    def lambda_now(context) -> float:
        return float(path_source.GetMyContextFromRoot(context).get_discrete_state(0).value()[0])

    return RunDiagram(
        diagram,
        loop.state_port(),
        scenario,
        set_state=lambda context: loop.SetInitialState(context, scenario.robot.q0, scenario.robot.qdot0),
        end=scenario.simulation.duration_max,
        value=lambda_now,
        on_chunk=on_chunk,
        diagnose=diagnose,
        **run,
    )


def RunDiagram(
    diagram,
    state_port,
    scenario: Scenario,
    *,
    set_state,
    end,
    value,
    on_chunk=None,
    diagnose=None,
    tick=None,
    log: RunLog | None = None,
    meshcat: MeshcatVisualizer | None = None,
    live: LiveServer | None = None,
):
    """Simulates ``diagram`` to ``end`` s, or until a system's event ends it (the path source's).

    ``set_state(root_context)`` sets the initial state; ``state_port`` is the
    robot's state, checked at the end of every 0.1 s step. ``on_chunk(t, value(context), context)``
    is called every 0.1 s of simulated time, or every :data:`STEP_TICKS` ticks if sooner
    (it may raise to stop the run).
    ``log`` is flushed every 0.5 s of simulated time (a killed run loses at
    most that); ``meshcat`` records the run and publishes the recording
    however the run ends; ``live`` is told the simulated time every step
    (and paces the run, if it was asked to).
    The 0.1 s steps end at whole ticks of ``tick`` (default: the scenario's
    algorithm period), at times equal to the diagram's own event times, so
    that they add no integration step: the run is bit for bit the one
    ``Simulator(diagram).AdvanceTo(end)`` makes with the scenario's
    :func:`~sm_drake.scenario.PlantSimulatorConfig` applied.
    Returns (the simulator's root context, wall time in s).

    Raises:
        NonFiniteError: the robot's state stopped being finite (a NaN or an
            infinity from anywhere upstream reaches it within one 5 ms
            sample), found at the end of a step; ``diagnose(context)`` names
            where it came from.
        IntegrationError: Drake's integrator gave up (an error-controlled
            scheme asked for more accuracy than it can reach).
    """
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    set_state(context)
    ApplySimulatorConfig(PlantSimulatorConfig(scenario.simulation), simulator)
    state_context = state_port.get_system().GetMyContextFromRoot(context)
    fault = []
    tick = scenario.simulation.algorithm_period if tick is None else tick
    # 0.1 s of simulated time, but never more than STEP_TICKS ticks: with a short period a
    # signal or a trap is still acted on within a bounded wall time.
    ticks_per_step = max(1, min(round(PROGRESS_INTERVAL_S / tick), STEP_TICKS))

    def advance() -> str | None:
        """Steps to ``end``; returns where a fault that Drake refused came from (None: no such fault)."""
        step, next_flush = 0, FLUSH_INTERVAL_S
        while context.get_time() < end:
            step += 1
            try:  # n * tick is how Drake computes a periodic event's time (offset 0): the same float
                status = simulator.AdvanceTo(min(end, step * ticks_per_step * tick))
            except RuntimeError as error:
                # Drake refuses non-finite inputs (NaN torques, say): a fault upstream if a block's
                # signals say so (or, with no diagnosis at hand, if Drake's message does).
                where = diagnose(context) if diagnose is not None else None
                if where is None and "NaN" not in str(error):
                    if type(error) is not RuntimeError:  # a block's own exception: not Drake's
                        raise
                    first = str(error).strip().splitlines()[0] if str(error).strip() else "no reason given"
                    raise IntegrationError(
                        f"the simulator stopped at t = {context.get_time():.4f} s: {first}"
                    ) from None
                fault.append(context.get_time())
                return where
            t = context.get_time()
            # Checked once a step, not by a monitor at every integration step (4.5 us a tick): a NaN
            # or an infinity makes the sum so. The path source ends the run at lambda_end itself.
            if not math.isfinite(state_port.Eval(state_context).sum()):
                fault.append(t)
                return None
            if log is not None and t >= next_flush - 1e-9:
                log.Flush()  # a killed run loses at most FLUSH_INTERVAL_S
                next_flush += FLUSH_INTERVAL_S
            if on_chunk is not None:
                on_chunk(t, value(context), context)
            if live is not None:
                live.Tick(t)
            if status.reason() == status.ReturnReason.kReachedTerminationCondition:
                return None
        return None

    if meshcat is not None:
        meshcat.StartRecording(set_transforms_while_recording=True)
    try:
        start = time.perf_counter()
        simulator.Initialize()
        where = advance()
        wall = time.perf_counter() - start
    finally:  # a trapped, faulty or interrupted run is replayed up to where it stopped
        if meshcat is not None:
            meshcat.StopRecording()
            meshcat.PublishRecording()
    if fault:
        if where is None and diagnose is not None:
            where = diagnose(context)
        where = where or "the robot's state"
        raise NonFiniteError(
            f"non-finite value found at t = {fault[0]:.4f} s, first in {where}; the run was stopped"
        )
    return context, wall


def _run(
    scenario,
    diagram,
    handles,
    sinks: Sinks,
    progress,
    log: RunLog | None = None,
    live: LiveServer | None = None,
) -> SimulationResult:
    watch = Watch(handles, progress)

    def on_chunk(t, lam, context):
        watch.Chunk(t, lam, lambda: SignalsIn(handles, context))

    meshcat = sinks.meshcat
    context, wall_time = RunToLambdaEnd(
        diagram, handles, scenario, on_chunk, _Diagnose(handles), log=log, meshcat=meshcat, live=live
    )
    t, rows = sinks.Rows(context)
    return MakeResult(scenario, handles, t, rows, wall_time)


def SignalsIn(handles, context) -> dict[str, dict]:
    """Block name -> its signals now (unpacked), in ``context``, the diagram's root context."""
    return {
        name: block.signal_layout.unpack(block.signals(block.GetMyContextFromRoot(context)))
        for name, block in handles.blocks().items()
    }


def _Diagnose(handles):
    def diagnose(context) -> str | None:
        blocks = handles.blocks().items()
        now = (
            (name, block.signal_layout.unpack(block.signals(block.GetMyContextFromRoot(context))))
            for name, block in blocks
        )
        return FirstNonFinite(now)

    return diagnose


def RunUntil(diagram, loop, scenario: Scenario, t: float):
    """The root context of ``diagram`` run as the scenario runs (same start, same integrator) to t s."""
    short = copy.deepcopy(scenario)
    short.simulation.duration_max = t
    context, _ = RunToLambdaEnd(diagram, loop, short)
    return context
