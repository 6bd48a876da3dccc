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
publish events would (:meth:`McapLogger.RecordMany`, :meth:`SceneLogger.Publish`).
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

from sm_drake import kernels
from sm_drake.diagram import AddTrackingControl, TrackingHandles, ValidateScenario
from sm_drake.log.foxglove_scene import TF_PERIOD_S
from sm_drake.log.mcap_log import RunLog
from sm_drake.log.tracking_log import TrackingLog
from sm_drake.paths import FlowerPath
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
    compiled: bool = True,
) -> SimulationResult:
    """Runs ``scenario`` offline (Section 6's integrator robot) as one loop over the blocks' arithmetic.

    The same result as ``simulate(scenario, offline=True)``: every signal of
    every tick, the robot's state, the task time. ``progress`` is called as
    ``progress(t, lambda)`` every 0.1 s of simulated time. ``diagram`` and
    ``handles``: the offline tracking diagram whose blocks to run (default: one
    made here); ``log``: its :class:`~sm_drake.log.tracking_log.TrackingLog`,
    open as ``run_log``, written whatever ends the run, with the messages the
    Simulator's run would write (where :func:`MainLoopFits`). ``compiled``: the
    ticks in the compiled loop where every block has its kernel; False, every
    tick by the blocks' own Python methods (where a breakpoint stops).
    The result's ``wall_time`` includes writing the log.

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
    loop = MainLoop(scenario, diagram, handles, Watch(handles, progress))
    start = time.perf_counter()
    try:
        loop.Run(compiled=compiled)
    finally:  # a trapped, faulty or interrupted run is logged up to where it stopped
        t, rows = loop.Rows()
        if log is not None:
            _Replay(handles, log, run_log, t, rows)
    return MakeResult(scenario, handles, t, rows, time.perf_counter() - start)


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


class MainLoop:
    """The blocks of one offline scheme (``handles`` of its ``diagram``), their states ``x`` (block name
    -> its discrete state, from the diagram's initial one), and the rows of the ticks run so far
    (:meth:`Rows`); :meth:`Run` runs them, :func:`RunMainLoop` runs a scenario."""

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

    def Run(self, *, compiled: bool = True) -> None:
        """Ticks from t = 0 until lambda reaches its end or ``simulation.duration_max``, in steps of 0.1 s
        (200 ticks at most) watched at their ends as the Simulator's run is
        (:func:`sm_drake.run.simulate.RunDiagram`): compiled where every block has its kernel
        (:func:`CompiledMainLoop`); else, and at a tick the compiled loop hands back, by the blocks' own
        methods."""
        scenario = self.scenario
        T, end = scenario.simulation.algorithm_period, scenario.simulation.duration_max
        step_ticks = max(1, min(round(PROGRESS_INTERVAL_S / T), STEP_TICKS))  # the diagram's run's steps
        compiled = CompiledMainLoop(self.handles, self.x) if compiled else None
        k, ended, past, last = 0, False, False, None
        while not (ended or past):
            rows = {name: np.empty((step_ticks, size)) for name, size in self.sizes.items()}
            chunk = [np.empty(step_ticks), rows, 0]
            self.chunks.append(chunk)
            t_rows, i = chunk[0], 0
            while i < step_ticks and not (ended or past):
                if compiled is not None:
                    done, reason = compiled(k, compiled.Rows(t_rows, rows, i), step_ticks - i)
                    i, k = i + done, k + done
                    chunk[2] = i
                    ended, past = reason == 1, reason == 2
                    if reason != 3:  # else the blocks' methods take the tick it handed back
                        continue
                if not k * T <= end:
                    past = True
                    break
                t_rows[i] = k * T  # as Drake times a periodic event (offset 0): the same float
                ended = self._Tick(k, rows, i)
                if compiled is not None:
                    compiled.Forget()
                i, k = i + 1, k + 1
                chunk[2] = i
            if i and k - i > 0:  # the end of the step before this one, whose last tick is this chunk's first
                try:
                    self._Watch(t_rows[0], last[0]["path_source"][last[1], 0], rows, 0)
                except BaseException:
                    chunk[2] = 1  # the run stops at that tick, as the diagram's does
                    raise
            if i:
                last = (rows, i - 1, t_rows[i - 1])
        if last is not None and (k - 1) % step_ticks:  # the last step, as the diagram's run reports it
            rows, i, t = last
            self._Watch(t, rows["path_source"][i, 0], rows, i)

    def _Tick(self, k: int, rows: dict[str, np.ndarray], i: int) -> bool:
        """Tick k by the blocks' own methods, its signals into row i of ``rows`` and its updates into the
        states; True when lambda reached its end."""
        handles, x, nq = self.handles, self.x, self.nq
        T = self.scenario.simulation.algorithm_period
        y = rows["robot"][i]
        handles.kinematic_robot.CalcState(x["kinematic_robot"], k * T, y)
        sh, ps, pc = rows["sensor_hold"][i], rows["path_source"][i], rows["path_conditioning"][i]
        kc, rr = rows["kinematic_controller"][i], rows["redundancy_resolution"][i]
        sa, gn = rows["speed_auto_regulation"][i], rows["spray_gun"][i]
        saa, rrs, controller = (
            handles.speed_auto_regulation,
            handles.redundancy_resolution,
            handles.kinematic_controller,
        )
        handles.sensor_hold.CalcSignals(x["sensor_hold"], lambda: y, sh)
        q, qdot = sh[:nq], sh[nq:]
        handles.path_source.CalcSignals(x["path_source"], [saa.LambdaDot(x["speed_auto_regulation"])], ps)
        handles.path_conditioning.CalcSignals(x["path_conditioning"], ps[3:6], ps[6:9], ps[9:12], pc)
        controller.CalcSignals(pc[0:3], pc[3:6], q, qdot, kc)
        rrs.CalcSignals(x["redundancy_resolution"], kc[9:12], q, qdot, rr)  # p_dot_d_sat
        extrapolated = self.scenario.speed_auto_regulation.tcp_between_samples == "extrapolated"
        p_dot_d = controller.Extrapolated(kc, k) if extrapolated else kc[6:9]
        saa.CalcSignals(x["speed_auto_regulation"], p_dot_d, rr[rrs.signal_layout.slices["qdot_d"]], sa)
        handles.spray_gun.CalcSignals(x["spray_gun"], kc[3:6], kc[12:15], gn)
        x_kr = x["kinematic_robot"]
        nv = len(y) - nq
        rows["kinematic_robot"][i] = x_kr[nv : 2 * nv]
        # The updates of tick k, each block from its own signals (into its own state).
        ended = handles.path_source.NextState(x["path_source"], ps)
        saa.NextState(x["speed_auto_regulation"], sa)
        handles.path_conditioning.NextState(x["path_conditioning"], pc)
        rrs.NextState(x["redundancy_resolution"], rr)
        handles.spray_gun.NextState(x["spray_gun"], gn)
        handles.sensor_hold.NextState(x["sensor_hold"], sh, y)
        if k % ticks_per_sample(self.scenario.joint_controller.period, T) == 0:
            handles.kinematic_robot.NextState(x_kr, k * T, y, rr[rrs.signal_layout.slices["qdot_d_sat"]])
        return ended

    def _Watch(self, t: float, lam: float, rows: dict[str, np.ndarray], i: int) -> None:
        """The robot's state finite, then the trap and the progress report, at time ``t`` (row ``i``
        of ``rows``: the tick's signals)."""
        blocks, y = self.blocks, rows["robot"][i]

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
    # The ticks between two events (the scene's, a flush's) recorded at once: the same calls in the same
    # order as one by one.
    count, times = len(t), t.tolist()
    every = [tf_ticks] if scene is not None else []
    every += [step_ticks] if run_log is not None else []
    events = sorted({k for period in every for k in range(0, count, period)})
    start = 0
    for k in events:
        sink.RecordMany(t[start : k + 1], values[start : k + 1])
        start, t_k = k + 1, times[k]
        if scene is not None and k % tf_ticks == 0:
            scene.Publish(t_k, robot.BodyPoses(q[k]), pca[k, p_ref_star], bool(on[k, 0] > 0.5))
        if run_log is not None and k % step_ticks == 0 and k > 0 and t_k >= next_flush - 1e-9:
            run_log.Flush()
            next_flush += FLUSH_INTERVAL_S
    sink.RecordMany(t[start:], values[start:])


def CompiledMainLoop(handles: TrackingHandles, x: dict[str, np.ndarray]) -> CompiledTicks | None:
    """The compiled Main Loop (``sm_drake.kernels``) on the blocks of ``handles`` and their states ``x``
    (:class:`CompiledTicks`), or None where a block has no kernel (``SM_DRAKE_KERNELS=numpy``, a
    constraint of another kind, noisy or late sensors)."""
    saa, pca, rrs = handles.speed_auto_regulation, handles.path_conditioning, handles.redundancy_resolution
    controller, gun, sensors = handles.kinematic_controller, handles.spray_gun, handles.sensor_hold
    kinematics, source = controller._kinematics, handles.path_source
    kernel = kernels.Compiled()
    blocks_compiled = saa._kernel and pca._kernel and rrs._kernel and rrs._sample_params is not None
    if (
        kernel is None
        or not blocks_compiled
        or kinematics._kernel is None
        or rrs._kinematics is not kinematics
    ):
        return None
    if sensors._noisy or sensors._latency or len(saa.constraints) > 8:
        return None
    scenario = handles.scenario
    T = scenario.simulation.algorithm_period
    nq, nv = kinematics.num_positions, kinematics.num_velocities
    columns = np.arange(nv)[kinematics.task_velocity_indices]
    path = source.path
    flower = [0.0] * 6
    if type(path) is FlowerPath:
        flower, evaluate = [*path.centre, path.radius, path.frequency, path.phase], None
    else:
        evaluate = path.evaluate
    layout = np.array(
        [
            T,
            scenario.simulation.duration_max,
            source.lambda_end,
            nq,
            nv,
            kinematics.n,
            len(saa.constraints),
            len(pca.names),
            len(rrs.names),
            kinematics.k,
            sensors._ticks,
            controller._ticks_per_sample,
            ticks_per_sample(scenario.joint_controller.period, T),
            scenario.speed_auto_regulation.tcp_between_samples == "extrapolated",
            *controller.K_p,
            controller.p_dot_max is not None,
            controller.p_dot_max or 0.0,
            gun.error_threshold,
            gun.p_dot_max,
            gun.proportional_flow,
            saa.lambda_dot_d,
            evaluate is not None,
            *flower,
            *columns,
        ],
        dtype=float,
    )
    params = (kinematics._kernel_params, rrs._sample_params, saa._kernel_params, pca._kernel_params)
    params += (rrs._kernel_params,)
    key = np.zeros(nq + nv + 1)  # the sample the kinematics out is of: none yet
    states = (
        x["path_source"],
        x["speed_auto_regulation"],
        x["path_conditioning"],
        x["redundancy_resolution"],
        x["spray_gun"],
        x["sensor_hold"],
        x["kinematic_robot"],
        np.empty(kinematics._kernel_size),
        np.empty(kernels.RrsSampleSize(kinematics.n, len(rrs.names), kinematics.k)),
        key,
    )
    names = (
        "path_source",
        "speed_auto_regulation",
        "path_conditioning",
        "kinematic_controller",
        "redundancy_resolution",
        "kinematic_robot",
        "sensor_hold",
        "spray_gun",
        "robot",
    )

    return CompiledTicks(kernel, (layout, *params, states), names, key, evaluate)


class CompiledTicks:
    """The compiled Main Loop on one scheme's blocks and states (:func:`CompiledMainLoop`)."""

    def __init__(self, kernel, arguments: tuple, names: tuple[str, ...], key: np.ndarray, evaluate):
        self._kernel, self._arguments, self._names = kernel, arguments, names
        self._key, self._evaluate = key, evaluate

    def Rows(self, t_rows: np.ndarray, rows: dict[str, np.ndarray], i: int) -> tuple:
        """Where the ticks go: from row i of ``t_rows`` and of each of ``rows`` (block name -> rows)."""
        return (t_rows[i:], *(rows[name][i:] for name in self._names))

    def __call__(self, k: int, out: tuple, count: int) -> tuple[int, int]:
        """Ticks k, k + 1, ... into ``out`` (:meth:`Rows`), at most ``count``: (ticks done, why it
        stopped: 0 ``count`` done, 1 lambda reached its end, 2 duration_max, 3 the next tick is the blocks'
        methods' to take)."""
        return self._kernel.main_loop(*self._arguments, out, k, count, self._evaluate)

    def Forget(self) -> None:
        """The kinematics and the RRS's sample are computed again at the next tick (after a tick the blocks'
        methods took, whose sample the loop has not seen)."""
        self._key[-1] = 0.0
