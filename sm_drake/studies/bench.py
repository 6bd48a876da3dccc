"""``sm-drake bench``: the paper's claims and the QP alternatives, measured side by side.

Writes ``bench.json`` and ``bench.md`` (the table BENCHMARKS.md shows) to the
output directory. Every figure is a median (with p99 where it is a cost per
call) measured in this one process, so ratios compare like with like on a
shared machine. ``--quick`` shortens every part to stay under a minute; its
numbers are for the test suite, not for the docs.
"""

from __future__ import annotations

import math
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from sm_drake import __version__
from sm_drake.blocks.path_conditioning import PathConditioning
from sm_drake.blocks.redundancy_resolution import RedundancyResolution
from sm_drake.blocks.speed_auto_regulation import SpeedAutoRegulation
from sm_drake.constraints import JointLimits, PointPlanes, ToolCone, WorkspacePlanes
from sm_drake.load import LoadScenario
from sm_drake.plan.offline import MakePlan
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.run.metrics import RunMetrics
from sm_drake.run.simulate import MakeTrackingDiagram, RunUntil, SimulationResult, simulate
from sm_drake.scenario import JointSpeedLimits, Scenario
from sm_drake.studies.baselines import MakeBaselineDiagram, QpResolvedRate, SimulateBaseline
from sm_drake.studies.peers import BenchPeers
from sm_drake.studies.timing import StandaloneContext, TickCalls

PAPER_US = {"speed_auto_regulation": 0.03, "path_conditioning": 0.6, "redundancy_resolution": 0.95}


def _times(call, repeat: int, setup=None) -> dict:
    samples = np.empty(repeat)
    for _ in range(min(50, repeat)):  # warm-up
        if setup:
            setup()
        call()
    for i in range(repeat):
        if setup:
            setup()
        start = time.perf_counter_ns()
        call()
        samples[i] = time.perf_counter_ns() - start
    return {"median_us": float(np.median(samples) / 1e3), "p99_us": float(np.percentile(samples, 99) / 1e3)}


def AlgorithmCosts(scenario: Scenario, repeat: int) -> dict:
    """Per-iteration cost of SAA, PCA and RRS at t = 1.5 s of the paper's run (constraints acting).

    Each block runs alone on the inputs and state it had then. ``function``:
    its computation of one tick; ``update``: its periodic update as Drake
    dispatches it (state invalidated first, so it recomputes). For the RRS,
    ``function`` is a tick with the sensors held (9 ticks in 10) and
    ``new_sample`` one that recomputes J+, N and the constraints (1 in 10).
    ``kernel``: the block's compiled kernel alone, on the inputs its ports
    gave (``kernel_new_sample``: the RRS's sample kernels, the kinematics
    included, then its tick); ``reads``: what its compiled tick reads from
    Drake alone (its ports' evaluations and its state), the rest of
    ``function``; ``kernels``: "compiled" or "numpy" (the numpy reference,
    ``SM_DRAKE_KERNELS=numpy``, has no kernel row).
    """
    diagram, handles, _ = MakeTrackingDiagram(scenario)
    run_context = RunUntil(diagram, handles, scenario, 1.5)
    out = {}
    for name in PAPER_US:
        block = handles.blocks()[name]
        context = StandaloneContext(block, run_context)
        s = np.empty(block.signal_layout.size)
        state = context.get_discrete_state().Clone()

        def invalidate(context=context, state=state):
            context.SetDiscreteState(state)

        row = {
            "function": _times(lambda block=block, c=context, s=s: block._CalcSignals(c, s), repeat),
            "update": _times(
                lambda block=block, c=context: block.EvalUniquePeriodicDiscreteUpdate(c),
                repeat,
                setup=invalidate,
            ),
            "paper_us": PAPER_US[name],
        }
        kernel = _KernelCall(block, context, s)
        if kernel is not None:
            row["kernel"] = _times(kernel, repeat)
            row["reads"] = _times(_Reads(block, context, s), repeat)
        if name == "redundancy_resolution":

            def forget(block=block):
                block._kinematics.forget()

            row["new_sample"] = _times(
                lambda block=block, c=context, s=s: block._CalcSignals(c, s), repeat, setup=forget
            )
            if kernel is not None:
                q, qdot = (block.get_input_port(i).Eval(context) for i in (1, 2))

                def new_sample(block=block, q=q, qdot=qdot, kernel=kernel):
                    block._at_sample(q, qdot)
                    kernel()

                row["kernel_new_sample"] = _times(new_sample, repeat, setup=forget)
        row["kernels"] = "compiled" if kernel is not None else "numpy"
        out[name] = row
    return out


def _Reads(block, context, s):
    """What the block's compiled tick reads from Drake, alone: its input ports' evaluations (the PCA's
    p_ref rates only where a constraint is active, as its tick) and its state."""
    ports = [block.get_input_port(i) for i in range(block.num_input_ports())]
    if isinstance(block, PathConditioning):
        x, p_ref = context.get_discrete_state(0).value(), ports[0].Eval(context)
        if not block._kernel.pca(block._kernel_params, x, p_ref, None, None, s):
            ports = ports[:1]

    def reads(ports=ports, context=context):
        for port in ports:
            port.Eval(context)
        context.get_discrete_state(0).value()

    return reads


def _KernelCall(block, context, s):
    """The block's compiled kernel alone on the inputs and state it reads (ports evaluated once), or None
    where the block runs its numpy reference."""
    k, params = block._kernel, getattr(block, "_kernel_params", None)
    if k is None:
        return None
    inputs = [block.get_input_port(i).Eval(context) for i in range(block.num_input_ports())]
    x = context.get_discrete_state(0).value()
    if isinstance(block, SpeedAutoRegulation):
        return lambda: k.saa(params, inputs[0], inputs[1], x, s)
    if isinstance(block, PathConditioning):
        return lambda: k.pca(params, x, *inputs, s)
    block._CalcSignals(context, s)  # the sample's packed arrays
    return lambda: k.rrs(params, block._packed, x, inputs[0], inputs[2], s)


def ControlTick(context, tick_blocks, slow_blocks, output_port, repeat: int) -> dict:
    """One 0.5 ms tick of the controller: every block but the plant, its output evaluated.

    The diagram's discrete state is reset (same values) before each tick, so
    every block recomputes; the 5 ms blocks count a tenth.
    """
    calls = TickCalls(context, tick_blocks, slow_blocks, output_port)
    fast = _times(calls["tick"], repeat, setup=calls["setup"])
    slow = [_times(call, repeat, calls["setup"]) for call in calls["slow"]]
    return {
        "median_us": fast["median_us"] + sum(x["median_us"] for x in slow) / 10,
        "p99_us": fast["p99_us"] + sum(x["p99_us"] for x in slow) / 10,
    }


def CycleTimeBound(result: SimulationResult, samples: int = 4000) -> dict:
    """The least time any speed profile takes along the executed path under the velocity limits.

    The executed trajectory is resampled at uniform lambda (q and the true
    tcp as functions of lambda); at each step the largest admissible
    lambda_dot is min(lambda_dot_d, p_dot_max / |dp/dlambda|,
    min_i qdot_max,i / |dq_i/dlambda|), and the bound is the integral of
    d(lambda) / lambda_dot_max.
    """
    scenario = result.scenario
    saa = scenario.speed_auto_regulation
    lam = result.signals["path_source"]["lambda"]
    moving = np.flatnonzero(np.diff(lam) > 0)
    lam_unique, first = np.unique(lam, return_index=True)
    grid = np.linspace(lam_unique[0], lam_unique[-1], samples)
    q = np.column_stack([np.interp(grid, lam_unique, result.q[first, j]) for j in range(result.q.shape[1])])
    kinematics = result.handles.kinematics
    p = np.empty((samples, 3))
    for i, qi in enumerate(q):
        kinematics.set_positions(qi)
        p[i] = kinematics.tcp_position()
    d_lam = np.diff(grid)
    dp = np.linalg.norm(np.diff(p, axis=0), axis=1) / d_lam
    dq = np.abs(np.diff(q, axis=0)) / d_lam[:, None]
    qdot_max = JointSpeedLimits(result.scenario.limits, q.shape[1])
    p_dot_max = result.scenario.limits.p_dot_max
    with np.errstate(divide="ignore"):
        limits = np.column_stack([np.full(len(d_lam), saa.lambda_dot_d), p_dot_max / dp, qdot_max / dq])
    lambda_dot_max = limits.min(axis=1)
    bound = float(np.sum(d_lam / lambda_dot_max))
    start = float(result.t[moving[0]]) if len(moving) else 0.0
    task = result.task_time if result.task_time is not None else math.nan
    return {
        "bound_s": bound,
        "saa_task_time_s": task,
        "saa_start_s": start,
        "ratio": task / bound,
        "ratio_after_start": (task - start) / bound,
    }


def BaselineRow(result, scenario: Scenario) -> dict:
    """A baseline's figures on ``scenario`` (:class:`~sm_drake.run.metrics.RunMetrics`: after its
    transient, each joint against its own limit), and its solver's."""
    metrics = RunMetrics.Of(
        t=result.t,
        e_p=result.signals["e_p"],
        workspace_sigma=result.workspace_sigma,
        configuration_sigma=result.configuration_sigma,
        qdot=result.qdot,
        limits=scenario.limits,
        transient=scenario.simulation.transient,
        task_time=result.task_time,
    )
    return {
        "solve_median_us": float(np.median(result.signals["solve_time"]) * 1e6),
        "solve_p99_us": float(np.percentile(result.signals["solve_time"], 99) * 1e6),
        **_Row(metrics),
        "failed_solves": int(result.signals["status"].sum()),
    }


def SmRow(result: SimulationResult) -> dict:
    """The sliding-mode scheme's figures (:class:`~sm_drake.run.metrics.RunMetrics`)."""
    return _Row(RunMetrics.OfRun(result))


def _Row(metrics: RunMetrics) -> dict:
    """The figures of one controller's run, as the report names them."""
    return {
        "task_time_s": metrics.task_time,
        "pca_violation_m": metrics.pca_violation,
        "rrs_violation": metrics.rrs_violation,
        "joint_speed_violation_rad_s": metrics.joint_speed_violation,
        "tracking_error_max_m": metrics.error_max,
        "tracking_error_rms_m": metrics.error_rms,
    }


def Growth(counts: list[int], repeat: int) -> dict:
    """Cost per tick with N more plane constraints (inactive, on the nozzle) on the RRS and in the QP."""
    rng = np.random.default_rng(5)
    scenario = LoadScenario()
    q0 = np.asarray(scenario.robot.q0)
    paper = [
        PointPlanes.Walls(0.01, -0.26, range(6), 0.1),
        JointLimits([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0], [5.55, 4.643, 4.521, 4.887, 3.491], 0.1),
        ToolCone(0.5, 0.03),
    ]
    canvas = [WorkspacePlanes.Canvas(0.07, -0.37, 0.177, -0.123, 0.03)]
    out = {}
    for n in counts:
        normals = rng.normal(size=(n, 3))
        planes = PointPlanes([f"g{i}" for i in range(n)], normals, np.full(n, 5.0), [5], 0.1)
        constraints = [*paper, planes]
        rrs = RedundancyResolution(RobotKinematics.Puma560(), constraints)
        qp = QpResolvedRate(RobotKinematics.Puma560(), canvas, constraints, qdot_max=np.ones(5))
        row = {}
        for label, block in (("sm", rrs), ("qp", qp)):
            context = block.CreateDefaultContext()
            block.GetInputPort("q").FixValue(context, q0)
            block.GetInputPort("qdot").FixValue(context, np.zeros(6))
            if label == "sm":
                block.GetInputPort("p_dot_d").FixValue(context, [0.0, 0.3, 0.1])
            else:
                block.GetInputPort("p_ref").FixValue(context, [0.7818, -0.15, 0.03])
                block.GetInputPort("p_ref_dot").FixValue(context, [0.0, 0.3, 0.1])
            forget = block._kinematics.forget
            s = np.empty(block.signal_layout.size)
            tick = _times(lambda block=block, c=context, s=s: block._CalcSignals(c, s), repeat)
            sample = _times(
                lambda block=block, c=context, s=s: block._CalcSignals(c, s), repeat, setup=forget
            )
            # A tick in 10 recomputes the sample (sensors at 5 ms, ticks at 0.5 ms).
            row[label] = {
                "tick_us": tick["median_us"],
                "sample_us": sample["median_us"],
                "mean_us": 0.9 * tick["median_us"] + 0.1 * sample["median_us"],
            }
        out[str(len(rrs.names))] = row
    return out


_START_UP = """
import sys, time
t0 = time.perf_counter()
from sm_drake.run.simulate import MakeTrackingDiagram, RunToLambdaEnd
from sm_drake.load import LoadScenario
t1 = time.perf_counter()
scenario = LoadScenario(overrides=["simulation.duration_max=0.0005"])
diagram, handles, _ = MakeTrackingDiagram(scenario)
t2 = time.perf_counter()
RunToLambdaEnd(diagram, handles, scenario)
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def StartUp(runs: int) -> dict:
    """Seconds from a fresh interpreter to the first tick: importing the package and Drake, loading the
    scenario and building the diagram (the model parsed twice: plant and controller), the first tick;
    medians of ``runs`` fresh processes, and the whole ``sm-drake run`` of one tick as a command."""
    parts = {"import_s": [], "build_s": [], "first_tick_s": [], "command_s": []}
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _START_UP], capture_output=True, text=True, check=True)
        for name, value in zip(("import_s", "build_s", "first_tick_s"), out.stdout.split(), strict=True):
            parts[name].append(float(value))
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "sm_drake", "run", "--no-log", "--set", "simulation.duration_max=0.0005"],
            capture_output=True,
            check=False,
        )
        parts["command_s"].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in parts.items()}


def MonteCarloThroughput(scenario: Scenario, runs: int, workers: int | None = None) -> dict:
    """Monte Carlo's runs per minute on a local Dask cluster (``sm-drake montecarlo``'s own study):
    perturbed online runs, timed from the cluster being up to the last run's row."""
    from sm_drake.studies.montecarlo import RunStudy

    marks = {}

    def progress(done, total):
        marks.setdefault(done, time.perf_counter())

    start = time.perf_counter()
    study = RunStudy(scenario, runs, seed=0, workers=workers, progress=progress)
    end = time.perf_counter()
    running = end - marks[0]
    outcomes: dict[str, int] = {}
    for row in study.rows:
        outcomes[row["outcome"]] = outcomes.get(row["outcome"], 0) + 1
    return {
        "runs": runs,
        "workers": study.workers,
        "simulated_s_per_run": scenario.simulation.duration_max,
        "outcomes": outcomes,
        "cluster_start_s": marks[0] - start,
        "running_s": running,
        "runs_per_minute": 60.0 * runs / running,
    }


def RunBenchmarks(quick: bool = False) -> dict:
    repeat = 300 if quick else 3000
    duration = 1.5 if quick else None
    overrides = [f"simulation.duration_max={duration}"] if duration else []
    scenario = LoadScenario(overrides=overrides)
    report: dict = {
        "command": "sm-drake bench" + (" --quick" if quick else ""),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": _machine(),
        "sm_drake": __version__,
    }
    report["algorithms"] = AlgorithmCosts(LoadScenario(), repeat)
    report["start_up"] = StartUp(1 if quick else 3)

    # Whole runs, side by side: no log, MCAP log, the QP and the differential IK baselines.
    runs = 1 if quick else 3
    walls = {"no log": [], "MCAP log": [], "offline": [], "offline plan": [], "offline, simulator": []}
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bench.mcap"
        for _ in range(runs):
            plain = simulate(scenario)
            walls["no log"].append(plain.wall_time)
            logged = simulate(scenario, log_path=log, overwrite=True)
            walls["MCAP log"].append(logged.wall_time)
            offline = simulate(scenario, offline=True)  # the Main Loop (run/main_loop.py)
            walls["offline"].append(offline.wall_time)
            simulated = simulate(scenario, offline=True, engine="simulator")
            walls["offline, simulator"].append(simulated.wall_time)
            _, planned = MakePlan(scenario, out=Path(tmp) / "plan.mcap", overwrite=True)
            walls["offline plan"].append(planned.wall_time)
        log_size = log.stat().st_size
    sim_time = plain.simulated_time
    wall = {name: statistics.median(values) for name, values in walls.items()}
    report["run"] = {
        "simulated_s": sim_time,
        "ticks": len(plain.t),
        "wall_no_log_s": statistics.median(walls["no log"]),
        "wall_mcap_log_s": statistics.median(walls["MCAP log"]),
        "real_time_factor_no_log": sim_time / statistics.median(walls["no log"]),
        "real_time_factor_mcap_log": sim_time / statistics.median(walls["MCAP log"]),
        "log_overhead": statistics.median(walls["MCAP log"]) / statistics.median(walls["no log"]) - 1,
        "log_mb_per_simulated_s": log_size / 1e6 / sim_time,
        # Offline (Section 6's integrator robot, no plant), the same scenario: no log, and
        # sm-drake plan's file (the MCAP log with /plan).
        "wall_offline_s": wall["offline"],
        "wall_offline_simulator_s": wall["offline, simulator"],
        "main_loop_speedup": wall["offline, simulator"] / wall["offline"],
        "wall_offline_plan_s": wall["offline plan"],
        "real_time_factor_offline": offline.simulated_time / wall["offline"],
        "real_time_factor_offline_simulator": offline.simulated_time / wall["offline, simulator"],
        "real_time_factor_plan": planned.simulated_time / wall["offline plan"],
        "offline_speedup_no_log": wall["no log"] / wall["offline"],
        "offline_speedup_logged": wall["MCAP log"] / wall["offline plan"],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }

    # One control tick (every block but the plant), SM against QP, same method.
    diagram, handles, _ = MakeTrackingDiagram(scenario)
    context = RunUntil(diagram, handles, scenario, 1.0)
    blocks = handles.blocks()
    fast = [b for name, b in blocks.items() if name not in ("joint_controller", "kinematic_controller")]
    sm_tick = ControlTick(
        context,
        fast,
        [handles.joint_controller],
        handles.redundancy_resolution.GetOutputPort("qdot_d"),
        repeat,
    )
    qp_diagram, loop, qp, _, _ = MakeBaselineDiagram(scenario, "qp")
    qp_context = RunUntil(qp_diagram, loop, scenario, 1.0)
    qp_tick = ControlTick(
        qp_context,
        [loop.path_source, loop.sensor_hold],
        [loop.joint_controller],
        qp.GetOutputPort("qdot_d"),
        repeat,
    )
    report["control_tick"] = {
        "sm": sm_tick,
        "qp": qp_tick,
        "ratio": sm_tick["median_us"] / qp_tick["median_us"],
    }
    report["peers"] = BenchPeers(quick)  # the tick against mink, in alternating rounds (peers extra)

    baseline_scenario = scenario if quick else LoadScenario()
    sm_full = plain if quick else simulate(baseline_scenario)
    report["baselines"] = {
        "sm": SmRow(sm_full),
        "qp": BaselineRow(SimulateBaseline(baseline_scenario, "qp"), baseline_scenario),
        "diffik": BaselineRow(SimulateBaseline(baseline_scenario, "diffik"), baseline_scenario),
    }
    report["cycle_time"] = CycleTimeBound(sm_full) if sm_full.completed else None
    report["growth"] = Growth([10, 100] if quick else [10, 100, 1000], 200 if quick else 1000)
    study = LoadScenario(overrides=["simulation.duration_max=0.3"]) if quick else LoadScenario()
    report["montecarlo"] = MonteCarloThroughput(study, runs=2 if quick else 6)
    return report


def _machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"
