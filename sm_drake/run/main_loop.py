"""The offline run as the appendix's Main Loop itself: the blocks' arithmetic in one loop, no dispatch.

A tracking diagram runs each 0.5 ms tick as Drake's Simulator does: every
block's callbacks, every input port evaluated through the cache, eight Python
blocks a tick. Section 6's offline execution (the integrator robot,
:class:`~sm_drake.blocks.kinematic_robot.KinematicRobot`) has no continuous
state, so nothing in it needs the Simulator: :func:`RunMainLoop` takes the
blocks of an offline diagram (``AddTrackingControl(..., offline=True)``: the
same blocks, the same rules, the same compiled kernels) and, tick by tick,
calls each block's ``CalcSignals`` and ``NextState`` (the very methods its
LeafSystem callbacks call) in the order of the Main Loop, with the wiring of
:func:`sm_drake.diagram.AddTrackingControl`, writing every signal of every
tick into arrays. It then hands the rows to the diagram's log sinks as their
publish events would (:meth:`McapLogger.Record`, :meth:`SceneLogger.Publish`).
The result and the log are ``simulate(scenario, offline=True)``'s, bit for
bit: the same ticks, signals, messages and errors (tests/test_main_loop.py).

:func:`sm_drake.run.simulate.simulate` runs an offline scenario this way
(``engine="auto"``) unless it is watched live; a diagram of yours (your path,
your constraints, several schemes, a sink of yours) runs in the Simulator.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from sm_drake.diagram import AddTrackingControl, TrackingHandles, ValidateScenario
from sm_drake.log.foxglove_scene import TF_PERIOD_S
from sm_drake.log.mcap_log import RunLog
from sm_drake.log.tracking_log import TrackingLog
from sm_drake.run.result import (
    FLUSH_INTERVAL_S,
    PROGRESS_INTERVAL_S,
    STEP_TICKS,
    FirstNonFinite,
    MakeResult,
    NonFiniteError,
    SimulationResult,
    Watch,
)
from sm_drake.scenario import Scenario, ticks_per_sample


def RunMainLoop(
    scenario: Scenario,
    *,
    progress: Callable[[float, float], None] | None = None,
    diagram=None,
    handles: TrackingHandles | None = None,
    log: TrackingLog | None = None,
    run_log: RunLog | None = None,
) -> SimulationResult:
    """Runs ``scenario`` offline (Section 6's integrator robot) as one loop over the blocks' arithmetic.

    The same result as ``simulate(scenario, offline=True)``: every signal of
    every tick, the robot's state, the task time. ``progress`` is called as
    ``progress(t, lambda)`` every 0.1 s of simulated time. ``diagram`` and
    ``handles``: the offline tracking diagram whose blocks to run (default: one
    made here); ``log``: its :class:`~sm_drake.log.tracking_log.TrackingLog`,
    open as ``run_log``, written whatever ends the run, with the messages the
    Simulator's run would write (where :func:`MainLoopFits`).

    Raises:
        ScenarioError: a bad scenario value (the rules a run holds it to).
        NonFiniteError: a NaN or an infinity stopped the run.
        TrappedError: lambda stood still for ``simulation.trap_time`` with constraints active.
    """
    if handles is None:
        ValidateScenario(scenario)
        builder = DiagramBuilder()
        handles = AddTrackingControl(builder, scenario, offline=True)
        diagram = builder.Build()  # owns the blocks; their default states are the run's initial state
    if not handles.offline:
        raise ValueError("the Main Loop runs the offline scheme (Section 6's integrator robot) alone")
    loop = _MainLoop(scenario, diagram, handles, Watch(handles, progress))
    start = time.perf_counter()
    try:
        loop.Run()
    finally:  # a trapped, faulty or interrupted run is logged up to where it stopped
        wall_time = time.perf_counter() - start
        t, rows = loop.Rows()
        if log is not None:
            _Replay(handles, log, run_log, t, rows)
    return MakeResult(scenario, handles, t, rows, wall_time)


def MainLoopFits(handles: TrackingHandles) -> bool:
    """Whether :func:`RunMainLoop` gives the run of the Simulator on ``handles``' diagram: an offline
    scheme whose 3D scene is published on ticks (every ``TF_PERIOD_S`` a whole number of ticks,
    at the same times)."""
    T = handles.scenario.simulation.algorithm_period
    ticks = round(TF_PERIOD_S / T)
    if not handles.offline or ticks < 1 or ticks * T != TF_PERIOD_S:
        return False
    last = math.ceil(handles.scenario.simulation.duration_max / TF_PERIOD_S)
    return all(m * TF_PERIOD_S == (m * ticks) * T for m in range(last + 1))


class _MainLoop:
    """The blocks of one offline scheme, their states, and the rows of the ticks run so far."""

    def __init__(self, scenario: Scenario, diagram, handles: TrackingHandles, watch: Watch):
        self.scenario, self.handles, self.watch = scenario, handles, watch
        self.blocks = handles.blocks()
        context = diagram.CreateDefaultContext()
        # Each block's discrete state: a copy of the diagram's initial state.
        self.x = {}
        for name, block in self.blocks.items():
            block_context = block.GetMyContextFromRoot(context)
            stateful = block_context.num_discrete_state_groups()
            self.x[name] = block_context.get_discrete_state(0).value().copy() if stateful else np.zeros(0)
        self.sizes = {name: block.signal_layout.size for name, block in self.blocks.items()}
        self.nq = handles.plant.num_positions(handles.robot)
        self.sizes["robot"] = self.nq + handles.plant.num_velocities(handles.robot)
        self.chunks: list[list] = []  # [tick times, block name -> rows, how many of them are run]

    def Rows(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(tick times in s, block name (and "robot") -> (ticks, size) rows) of the ticks run."""
        chunks = self.chunks
        t = np.concatenate([np.zeros(0), *(times[:count] for times, _, count in chunks)])
        rows = {
            name: np.concatenate([np.zeros((0, size)), *(rows[name][:count] for _, rows, count in chunks)])
            for name, size in self.sizes.items()
        }
        return t, rows

    def Run(self) -> None:
        """Ticks from t = 0 until lambda reaches its end or ``simulation.duration_max``, watched at the
        end of every 0.1 s step as the Simulator's run is (:func:`sm_drake.run.simulate.RunDiagram`)."""
        handles, x, nq = self.handles, self.x, self.nq
        source, saa, pca = handles.path_source, handles.speed_auto_regulation, handles.path_conditioning
        controller, rrs, gun = handles.kinematic_controller, handles.redundancy_resolution, handles.spray_gun
        sensors, robot = handles.sensor_hold, handles.kinematic_robot
        x_ps, x_saa, x_pca = x["path_source"], x["speed_auto_regulation"], x["path_conditioning"]
        x_rrs, x_gun, x_sh, x_kr = (
            x["redundancy_resolution"],
            x["spray_gun"],
            x["sensor_hold"],
            x["kinematic_robot"],
        )
        rrs_at = rrs.signal_layout.slices
        qdot_d_at, qdot_d_sat_at = rrs_at["qdot_d"], rrs_at["qdot_d_sat"]
        n_robot = self.sizes["robot"] - nq
        scenario = self.scenario
        extrapolated = scenario.speed_auto_regulation.tcp_between_samples == "extrapolated"
        T, end = scenario.simulation.algorithm_period, scenario.simulation.duration_max
        robot_ticks = ticks_per_sample(scenario.joint_controller.period, T)
        step_ticks = max(1, min(round(PROGRESS_INTERVAL_S / T), STEP_TICKS))  # the diagram's run's steps
        lambda_dot = np.zeros(1)
        y = np.empty(self.sizes["robot"])  # the robot's state at this tick

        def state_in():  # what the sensors read at a sampling tick
            return y

        k, ended = 0, False
        while not ended and k * T <= end:
            t_rows = np.empty(step_ticks)
            rows = {name: np.empty((step_ticks, size)) for name, size in self.sizes.items()}
            s_ps, s_saa, s_pca = rows["path_source"], rows["speed_auto_regulation"], rows["path_conditioning"]
            s_kc, s_rrs, s_gun = (
                rows["kinematic_controller"],
                rows["redundancy_resolution"],
                rows["spray_gun"],
            )
            s_sh, s_kr, s_robot = rows["sensor_hold"], rows["kinematic_robot"], rows["robot"]
            chunk = [t_rows, rows, 0]
            self.chunks.append(chunk)
            i = 0
            while i < step_ticks and not ended and k * T <= end:
                t = k * T  # as Drake times a periodic event (offset 0): the same float
                t_rows[i] = t
                robot.CalcState(x_kr, t, y)
                s_robot[i] = y
                sh, ps, pc, kc, rr = s_sh[i], s_ps[i], s_pca[i], s_kc[i], s_rrs[i]
                sensors.CalcSignals(x_sh, state_in, sh)
                q, qdot = sh[:nq], sh[nq:]
                lambda_dot[0] = saa.LambdaDot(x_saa)
                source.CalcSignals(x_ps, lambda_dot, ps)
                pca.CalcSignals(x_pca, ps[3:6], ps[6:9], ps[9:12], pc)
                controller.CalcSignals(pc[0:3], pc[3:6], q, qdot, kc)
                rrs.CalcSignals(x_rrs, kc[9:12], q, qdot, rr)  # p_dot_d_sat
                p_dot_d = controller.Extrapolated(kc, k) if extrapolated else kc[6:9]
                saa.CalcSignals(x_saa, p_dot_d, rr[qdot_d_at], s_saa[i])
                gun.CalcSignals(x_gun, kc[3:6], kc[12:15], s_gun[i])
                s_kr[i] = x_kr[n_robot : 2 * n_robot]
                i += 1
                chunk[2] = i
                if k % step_ticks == 0 and k > 0:
                    self._Watch(t, x_ps[0], y, rows, i - 1)  # the end of a step, before its updates
                # The updates of tick k, each block from its own signals (into its own state).
                ended = source.NextState(x_ps, ps)
                saa.NextState(x_saa, s_saa[i - 1])
                pca.NextState(x_pca, pc)
                rrs.NextState(x_rrs, rr)
                gun.NextState(x_gun, s_gun[i - 1])
                sensors.NextState(x_sh, sh, y)
                if k % robot_ticks == 0:
                    robot.NextState(x_kr, t, y, rr[qdot_d_sat_at])
                k += 1
            if (ended or not k * T <= end) and (k - 1) % step_ticks:  # the last step, as the diagram's
                self._Watch(t, x_ps[0], y, rows, i - 1)

    def _Watch(self, t: float, lam: float, y: np.ndarray, rows: dict[str, np.ndarray], i: int) -> None:
        """The robot's state finite, then the trap and the progress report, at time ``t`` (row ``i``
        of ``rows``: the tick's signals)."""
        blocks = self.blocks

        def now():
            return {name: block.signal_layout.unpack(rows[name][i]) for name, block in blocks.items()}

        if not math.isfinite(y.sum()):
            where = FirstNonFinite(now().items()) or "the robot's state"
            raise NonFiniteError(
                f"non-finite value found at t = {t:.4f} s, first in {where}; the run was stopped"
            )
        self.watch.Chunk(t, lam, now)


def _Replay(handles: TrackingHandles, log: TrackingLog, run_log: RunLog | None, t, rows) -> None:
    """Hands the rows to the log's sinks as the diagram's publish events would, flushing the file every
    ``FLUSH_INTERVAL_S`` of simulated time at the ends of the 0.1 s steps as the Simulator's run does."""
    sink, scene, robot = log.sink, log.scene, handles.kinematic_robot
    values = np.concatenate([rows[name] for name in sink.layouts], axis=1)
    T = handles.scenario.simulation.algorithm_period
    tf_ticks = round(TF_PERIOD_S / T)
    step_ticks = max(1, min(round(PROGRESS_INTERVAL_S / T), STEP_TICKS))
    nq = handles.plant.num_positions(handles.robot)
    q, p_ref_star = rows["robot"][:, :nq], handles.path_conditioning.signal_layout.slices["p_ref_star"]
    pca, on = rows["path_conditioning"], rows["spray_gun"][:, handles.spray_gun.signal_layout.slices["on"]]
    if scene is not None:
        scene.PublishStatic(0.0)
    next_flush = FLUSH_INTERVAL_S
    for k, t_k in enumerate(t.tolist()):
        sink.Record(t_k, values[k])
        if scene is not None and k % tf_ticks == 0:
            scene.Publish(t_k, robot.BodyPoses(q[k]), pca[k, p_ref_star], bool(on[k, 0] > 0.5))
        if run_log is not None and k % step_ticks == 0 and k > 0 and t_k >= next_flush - 1e-9:
            run_log.Flush()
            next_flush += FLUSH_INTERVAL_S
