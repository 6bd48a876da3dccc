"""Executing a plan, Section 6: hybrid (the scheme online with the plan as reference) or open loop.

- :func:`ExecuteHybrid` runs the scheme online on the plant, a checked plan
  beside it as the reference, and compares them (:class:`PlanComparison`).
- :func:`ReplayOpenLoop` sends the plan's qdot_d to the joint controller
  with no scheme in the loop, as a robot controller replaying it would.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass

import foxglove
import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.blocks.plan_player import PlanPlayer
from sm_drake.diagram import ValidateScenario
from sm_drake.files import CheckLogPath
from sm_drake.log.foxglove_scene import AddReplaySceneLogger
from sm_drake.log.live import ServeLive
from sm_drake.log.mcap_log import AddMcapLogger, RunLog, robot_layout
from sm_drake.plan.file import WritePlanChannel
from sm_drake.plan.plan import Plan, PlanError, TcpPositions
from sm_drake.plan.requirements import RequireMatchingScenario, RequirePassed
from sm_drake.robot.plant import MakeKinematics
from sm_drake.robot_loop import AddRobot
from sm_drake.run.simulate import RunDiagram, SimulationResult, simulate
from sm_drake.scenario import DumpScenario, Scenario


@dataclass
class PlanComparison:
    """An execution against its plan, sample by sample.

    Hybrid: each plan sample after the initial transient is matched with the
    execution where lambda is the same (the same point of the path), so a
    slower execution is a time difference, not a deviation (during the
    transient lambda hardly moves, so it matches nothing). Open loop: every
    sample, matched at the same time (it has no lambda).
    """

    mode: str  # "hybrid" or "open loop"
    samples: int  # plan samples compared (those the execution reached)
    after: float  # s, only plan samples after this time are compared
    tcp_deviation: float  # max |p - p_plan|, m
    tcp_deviation_t: float  # s, the plan's time of it
    tcp_deviation_rms: float  # m
    joint_deviation: float  # max |q_i - q_plan_i|, rad
    joint_deviation_joint: int  # 1-based
    joint_deviation_t: float  # s, the plan's time of it
    plan_task_time: float | None  # s
    task_time: float | None  # s, the execution's (None for open loop: it has no lambda)

    def format(self) -> str:
        matched = "at equal lambda" if self.mode == "hybrid" else "at equal time"
        if self.after > 0:
            matched += f", after {self.after:g} s"
        lines = [
            f"  plan vs execution ({self.mode}, {self.samples} samples {matched}): largest tcp deviation "
            f"{self.tcp_deviation * 1e3:.2f} mm at t = {self.tcp_deviation_t:.3f} s "
            f"(RMS {self.tcp_deviation_rms * 1e3:.2f} mm)",
            f"  largest joint deviation {self.joint_deviation:.4f} rad, joint {self.joint_deviation_joint} "
            f"at t = {self.joint_deviation_t:.3f} s",
        ]
        if self.task_time is not None and self.plan_task_time is not None:
            lines.append(
                f"  task time: {self.task_time:.3f} s executed, {self.plan_task_time:.3f} s planned "
                f"({self.task_time - self.plan_task_time:+.3f} s)"
            )
        return "\n".join(lines)


def ComparePlan(
    plan: Plan, t: np.ndarray, q: np.ndarray, kinematics, *, lam=None, task_time=None, after: float = 0.0
) -> PlanComparison:
    """Compares an execution (joint positions ``q`` at times ``t``) with ``plan``.

    With ``lam`` (the execution's lambda at ``t``), samples are matched at
    equal lambda, interpolating between the execution's ticks; without it, at
    equal time. Only the plan's samples later than ``after`` are compared.
    """
    plan = _Later(plan, after)
    if lam is None:
        index = np.minimum(np.searchsorted(t, plan.t - 1e-9), len(t) - 1)
        reached = np.abs(t[index] - plan.t) < 1e-9
        executed_q = q[index[reached]]
    else:
        lam = np.maximum.accumulate(np.asarray(lam, dtype=float))
        # Past the first samples (lambda still at its start), the first tick at or past lambda_k.
        upper = np.searchsorted(lam, plan.lam, side="left")
        reached = upper < len(lam)
        upper = np.maximum(upper[reached], 1)
        before = upper - 1
        span = lam[upper] - lam[before]
        w = np.where(span > 0, (plan.lam[reached] - lam[before]) / np.where(span > 0, span, 1.0), 1.0)
        w = np.clip(w, 0.0, 1.0)[:, None]
        executed_q = (1 - w) * q[before] + w * q[upper]
    if not reached.any():
        raise PlanError(
            f"the execution reached none of the plan's samples after {after:g} s: nothing to compare"
        )
    planned_q = plan.q[reached]
    dq = np.abs(executed_q - planned_q)
    k, j = np.unravel_index(int(np.argmax(dq)), dq.shape)
    dp = np.linalg.norm(TcpPositions(kinematics, executed_q) - plan.p[reached], axis=1)
    worst = int(np.argmax(dp))
    times = plan.t[reached]
    return PlanComparison(
        mode="open loop" if lam is None else "hybrid",
        samples=int(reached.sum()),
        after=after,
        tcp_deviation=float(dp[worst]),
        tcp_deviation_t=float(times[worst]),
        tcp_deviation_rms=float(math.sqrt(np.mean(dp**2))),
        joint_deviation=float(dq[k, j]),
        joint_deviation_joint=int(j) + 1,
        joint_deviation_t=float(times[k]),
        plan_task_time=plan.task_time,
        task_time=task_time,
    )


def _Later(plan: Plan, after: float) -> Plan:
    """The samples of ``plan`` later than ``after`` (all of them when after <= 0)."""
    keep = plan.t > after if after > 0 else np.ones(len(plan.t), dtype=bool)
    if not keep.any():
        raise PlanError(f"plan {plan.source} ends at {plan.t[-1]:.3f} s, before {after:g} s")
    parts = {name: getattr(plan, name)[keep] for name in ("t", "lam", "q", "qdot_d", "p")}
    return dataclasses.replace(plan, **parts)


def ExecuteHybrid(
    plan: Plan,
    scenario: Scenario,
    *,
    log_path=None,
    overwrite: bool = False,
    progress=None,
    meshcat=None,
    live=None,
) -> tuple[SimulationResult, PlanComparison]:
    """Section 6's hybrid execution: a checked plan, then the scheme online on the plant.

    ``live``: a :class:`~sm_drake.log.live.LiveView` to stream the run to Foxglove.

    The scheme runs as in an online run (it corrects the initial error and
    the model's errors); the plan is its reference: the log gets the plan's
    ``/plan`` channel, the comparison says how far the execution went from it.

    Raises:
        PlanError: the plan is for another scenario or failed its check (nothing is run or written).
    """
    RequireMatchingScenario(plan, scenario)
    RequirePassed(plan)
    transient = scenario.simulation.transient
    if plan.t[-1] <= transient:
        raise PlanError(
            f"plan {plan.source} ends at {plan.t[-1]:.3f} s, within the {transient:g} s transient"
        )

    def add_plan(context, writer, sink):
        WritePlanChannel(plan, context, writer, role="reference", sink=sink)

    result = simulate(
        scenario,
        progress=progress,
        log_path=log_path,
        overwrite=overwrite,
        meshcat=meshcat,
        log_opened=add_plan,
        live=live,
    )
    comparison = ComparePlan(
        plan,
        result.t,
        result.q,
        result.handles.kinematics,
        lam=result.signals["path_source"]["lambda"],
        task_time=result.task_time,
        after=scenario.simulation.transient,
    )
    return result, comparison


@dataclass
class ReplayResult:
    """An open-loop replay: the plant's state at every T_R instant."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    comparison: PlanComparison
    wall_time: float


def ReplayOpenLoop(
    plan: Plan, scenario: Scenario, *, log_path=None, overwrite: bool = False, progress=None, live=None
) -> ReplayResult:
    """Sends the plan's qdot_d to the joint controller on the plant, with no scheme in the loop.

    The plant and joint controller are the online run's (``scenario.perturbation``
    included). With ``log_path``, the MCAP log has ``/plan_player``,
    ``/joint_controller``, ``/robot`` (every T_R), ``/plan``, and /tf and /scene (the robot, the
    plan's tcp path, the scenario's planes). ``progress(t, t_end)``
    is called every 0.1 s of simulated time. ``live``: a :class:`~sm_drake.log.live.LiveView`
    to stream those channels to Foxglove, with or without a file.

    Raises:
        ScenarioError: a bad scenario value (nothing is run or written).
        PlanError: the plan is for another scenario (nothing is run or written).
        NonFiniteError: the robot's state stopped being finite.
    """
    ValidateScenario(scenario)
    RequireMatchingScenario(plan, scenario)
    if log_path is not None:
        CheckLogPath(log_path, overwrite=overwrite)
    builder = DiagramBuilder()
    T_R = plan.period
    driven = AddRobot(builder, scenario)
    plant, robot, scene_graph, joints = (
        driven.plant,
        driven.robot,
        driven.scene_graph,
        driven.joint_controller,
    )
    player = builder.AddNamedSystem("plan_player", PlanPlayer(plan.q, plan.qdot_d, period=T_R))
    builder.Connect(player.GetOutputPort("qdot_d"), joints.GetInputPort("qdot_d"))
    state = plant.get_state_output_port(robot)
    nq, nv = plant.num_positions(robot), plant.num_velocities(robot)
    logged = log_path is not None or live is not None
    context_foxglove = foxglove.Context() if logged else None
    if not logged:
        log = LogVectorOutput(state, builder, publish_period=T_R)
    else:
        channels = {
            "plan_player": (player.GetOutputPort("signals"), None),
            "joint_controller": (joints.GetOutputPort("signals"), None),
            "robot": (state, robot_layout(nq, nv)),
        }
        mcap = AddMcapLogger(builder, context_foxglove, channels, period=T_R)
        AddReplaySceneLogger(
            builder, scenario, plant, scene_graph, robot, context_foxglove, path=plan.p, sink=mcap
        )
    diagram = builder.Build()
    kinematics = MakeKinematics(scenario.robot, joints.plant, joints.instance)
    end = float(plan.t[-1]) + 0.5 * T_R  # past the last sample, so it is recorded

    def set_state(root_context):
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(plant_context, robot, plan.q[0])
        plant.SetVelocities(plant_context, robot, np.asarray(scenario.robot.qdot0, dtype=float))

    def run(run_log=None, server=None):
        def report(t, value, context):
            if progress is not None:
                progress(t, end)

        return RunDiagram(
            diagram,
            state,
            scenario,
            set_state=set_state,
            end=end,
            value=lambda c: c.get_time(),
            on_chunk=report,
            tick=T_R,
            log=run_log,
            live=server,
        )

    if not logged:
        context, wall = run()
        found = log.FindLog(context)
        t, x = found.sample_times().copy(), found.data().T.copy()
    else:
        with contextlib.ExitStack() as stack:
            server = None
            if live is not None:
                server = ServeLive(stack, live, context_foxglove, mcap, file=log_path is not None)
            run_log = None
            if log_path is not None:
                run_log = stack.enter_context(
                    RunLog(log_path, context_foxglove, mcap, {}, DumpScenario(scenario), overwrite=overwrite)
                )
            if run_log is not None:
                WritePlanChannel(plan, context_foxglove, run_log.writer, role="reference", sink=mcap)
            context, wall = run(run_log, server)
            t, rows = mcap.Recorded()
            x = rows["robot"]
    comparison = ComparePlan(plan, t, x[:, :nq], kinematics)
    return ReplayResult(t=t, q=x[:, :nq], qdot=x[:, nq:], comparison=comparison, wall_time=wall)
