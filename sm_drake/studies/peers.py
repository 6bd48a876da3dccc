"""The control tick beside its peers, in alternating rounds (``sm-drake bench``'s peers rows).

:func:`PeerTicks` times one control tick of the scheme, of its floor (the
blocks computing nothing), of the QP baseline and of mink
(:mod:`sm_drake.studies.mink_peer`, the optional ``peers`` extra), in
alternating rounds in one process, on the same sampled states of the case
study and of the Panda wall scenario.
"""

from __future__ import annotations

import contextlib
import time
import warnings

import numpy as np

from sm_drake.scenario import Scenario
from sm_drake.studies.mink_peer import PEER_SCENARIOS, SOLVER, Available, MinkPeer
from sm_drake.studies.timing import CompiledTickCalls, TickCalls


def _Contestants(scenario: Scenario, at: float) -> dict:
    """Each contestant of :func:`PeerTicks` as its tick (a callable), the setups of a held and of a
    new-sample tick and its 5 ms blocks' updates: the scheme, its floor, the QP and mink in their robot
    loops at t = ``at`` s of their own runs; mink alone and its solver on the scheme's sampled state."""
    from sm_drake.run.simulate import MakeTrackingDiagram, RunUntil
    from sm_drake.studies.baselines import MakeBaselineDiagram

    out = {}
    diagram, handles, _ = MakeTrackingDiagram(scenario)
    context = RunUntil(diagram, handles, scenario, at)
    blocks = handles.blocks()
    fast = [b for name, b in blocks.items() if name not in ("joint_controller", "kinematic_controller")]
    kinematics = {id(k): k for b in blocks.values() if (k := getattr(b, "_kinematics", None)) is not None}
    out["sm"] = TickCalls(
        context,
        fast,
        [handles.joint_controller],
        handles.redundancy_resolution.GetOutputPort("qdot_d"),
        [k.forget for k in kinematics.values()],
    )
    hold = handles.sensor_hold.GetMyContextFromRoot(context)
    path = handles.path_source.GetMyContextFromRoot(context)
    sample = {
        "q": handles.sensor_hold.GetOutputPort("q").Eval(hold).copy(),
        "p_ref": handles.path_source.GetOutputPort("p_ref").Eval(path).copy(),
        "p_ref_dot": handles.path_source.GetOutputPort("p_ref_dot").Eval(path).copy(),
    }
    for kind in ("qp", "mink"):
        qp_diagram, loop, controller, _, _ = MakeBaselineDiagram(scenario, kind)
        qp_context = RunUntil(qp_diagram, loop, scenario, at)
        forget = controller.peer.forget if kind == "mink" else controller._kinematics.forget
        out[kind] = TickCalls(
            qp_context,
            [loop.path_source, loop.sensor_hold],
            [loop.joint_controller],
            controller.GetOutputPort("qdot_d"),
            [forget],
        )
    with _NoArithmetic():
        diagram, handles, _ = MakeTrackingDiagram(scenario)
    context = RunUntil(diagram, handles, scenario, at)
    blocks = handles.blocks()
    out["sm_floor"] = TickCalls(
        context,
        [b for name, b in blocks.items() if name not in ("joint_controller", "kinematic_controller")],
        [handles.joint_controller],
        handles.redundancy_resolution.GetOutputPort("qdot_d"),
        [],
    )
    out["sm_compiled"] = CompiledTickCalls(scenario, at)
    peer = MinkPeer(scenario)
    peer.set_positions(sample["q"])

    def alone():
        peer.set_positions(sample["q"])
        peer.solve(sample["p_ref"], sample["p_ref_dot"])

    out["mink_alone"] = {"tick": alone, "setup": lambda: None, "new": peer.forget, "slow": []}
    solve = peer.solver_call(sample["p_ref"], sample["p_ref_dot"])
    out["mink_qp_solve"] = {"tick": solve, "setup": lambda: None, "new": solve, "slow": []}
    return out


@contextlib.contextmanager
def _NoArithmetic():
    """Blocks made inside it compute nothing: each tick reads its inputs and writes zeros, the joint
    controller's update does nothing (``tools/bench_floor.py``'s floor, for one tick)."""
    from sm_drake.blocks.joint_controller import JointController
    from sm_drake.blocks.kinematic_controller import KinematicController
    from sm_drake.blocks.path_conditioning import PathConditioning
    from sm_drake.blocks.path_source import PathSource
    from sm_drake.blocks.redundancy_resolution import RedundancyResolution
    from sm_drake.blocks.sensor_hold import SensorHold
    from sm_drake.blocks.speed_auto_regulation import SpeedAutoRegulation
    from sm_drake.blocks.spray_gun import SprayGun

    def hollow(self, context, s):
        for i in range(self.num_input_ports()):
            self.get_input_port(i).Eval(context)
        s[:] = 0.0

    blocks = (PathSource, SpeedAutoRegulation, PathConditioning, KinematicController, RedundancyResolution)
    saved = [(b, "_CalcSignals", b._CalcSignals) for b in (*blocks, SensorHold, SprayGun)]
    saved.append((JointController, "_Update", JointController._Update))
    try:
        for block, name, _ in saved[:-1]:
            setattr(block, name, hollow)
        JointController._Update = lambda self, context, discrete_state: None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # hollow blocks leave the scenario's checks aside
            yield
    finally:
        for block, name, calc in saved:
            setattr(block, name, calc)


def _Samples(call, setup, repeat: int) -> np.ndarray:
    out = np.empty(repeat)
    for i in range(repeat):
        setup()
        start = time.perf_counter_ns()
        call()
        out[i] = time.perf_counter_ns() - start
    return out / 1e3


def PeerTicks(scenario_names=PEER_SCENARIOS, *, rounds: int = 5, repeat: int = 400, at: float = 1.0) -> dict:
    """One control tick of the scheme, the QP baseline and mink, µs, in alternating rounds.

    Each contestant is timed at t = ``at`` s of its own run of each scenario
    (``sm``, ``qp``, ``mink``: the whole controller in its robot loop, as
    ``bench.ControlTick`` times it), and ``mink_alone`` on the scheme's
    sampled state (its kinematics and QP, no Drake: what a mink user pays),
    ``mink_qp_solve`` the solver's call alone on that tick's QP, and ``sm_compiled`` the scheme's tick
    in the compiled Main Loop (every block's kernel in one call, at ``at`` s of the offline run).
    A round times every contestant ``repeat`` ticks with the sensors held and
    ``repeat // 9`` at a new sample (kinematics memos dropped), the order
    rotating round by round; the medians are over all rounds, and a tick's
    mean is 0.9 held + 0.1 new sample + the 5 ms blocks' updates / 10.
    """
    from importlib.metadata import version

    from sm_drake.load import LoadScenario

    out: dict = {
        "rounds": rounds,
        "repeat": repeat,
        "at_s": at,
        "mink": version("mink"),
        "solver": f"{SOLVER} {version(SOLVER)}",
        "robots": {},
    }
    for name in scenario_names:
        contestants = _Contestants(LoadScenario(name), at)
        kinds = list(contestants)
        samples = {kind: {"held": [], "new": [], "slow": []} for kind in kinds}
        for kind in kinds:  # warm-up
            c = contestants[kind]
            _Samples(c["tick"], c["setup"], 20)
            _Samples(c["tick"], c["new"], 5)
        for r in range(rounds):
            for kind in kinds[r % len(kinds) :] + kinds[: r % len(kinds)]:
                c = contestants[kind]
                samples[kind]["held"].append(_Samples(c["tick"], c["setup"], repeat))
                samples[kind]["new"].append(_Samples(c["tick"], c["new"], max(5, repeat // 9)))
                for update in c["slow"]:
                    samples[kind]["slow"].append(_Samples(update, c["setup"], max(5, repeat // 9)))
        row = {}
        for kind in kinds:
            held = float(np.median(np.concatenate(samples[kind]["held"])))
            new = float(np.median(np.concatenate(samples[kind]["new"])))
            slow = float(np.median(np.concatenate(samples[kind]["slow"]))) if samples[kind]["slow"] else 0.0
            row[kind] = {
                "held_us": held,
                "new_sample_us": new,
                "slow_us": slow,
                "mean_us": 0.9 * held + 0.1 * new + slow / 10,
            }
        row["ratio_to_mink_alone"] = row["sm"]["mean_us"] / row["mink_alone"]["mean_us"]
        row["ratio_to_mink_in_loop"] = row["sm"]["mean_us"] / row["mink"]["mean_us"]
        row["ratio_to_qp"] = row["sm"]["mean_us"] / row["qp"]["mean_us"]
        row["compiled_ratio_to_mink_alone"] = row["sm_compiled"]["mean_us"] / row["mink_alone"]["mean_us"]
        out["robots"][name] = row
    return out


SKIPPED = "peers: skipped, mink is not installed (pip install 'sm-drake[peers]')"


def BenchPeers(quick: bool = False) -> dict:
    """``sm-drake bench``'s peers rows: :func:`PeerTicks`, or ``{"skipped": SKIPPED}`` without the extra."""
    if not Available():
        return {"skipped": SKIPPED}
    if quick:
        return PeerTicks(rounds=2, repeat=40, at=0.1)
    return PeerTicks(rounds=7, repeat=400, at=1.0)
