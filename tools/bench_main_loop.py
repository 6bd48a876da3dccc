"""The offline run three ways, side by side: Drake's Simulator over the diagram, the Main Loop by the
blocks' own methods, and the compiled Main Loop (sm_drake/run/main_loop.py), in alternating rounds.

Each round runs the scenario (default: the paper's case study) offline to its end with each engine,
without a log and with the plan file's log (``simulate(..., offline=True, log_path=...)``), and times
one tick of the compiled loop as a call (held sensors / a new sample). Prints the medians and the
real-time factors; every engine's result is checked equal to the Simulator's, bit for bit.

    .venv/bin/python tools/bench_main_loop.py [--scenario NAME] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.run.main_loop import RunMainLoop
from sm_drake.run.simulate import simulate
from sm_drake.studies.timing import CompiledTickCalls


def _Equal(a, b) -> bool:
    same = np.array_equal(a.t, b.t) and np.array_equal(a.q, b.q)
    for block, signals in a.signals.items():
        for name, value in signals.items():
            same = same and np.array_equal(value, b.signals[block][name], equal_nan=True)
    return same


def _Offline(scenario, engine: str, log_path=None):
    if engine == "blocks' methods":  # the Main Loop by the blocks' own Python methods
        builder = DiagramBuilder()
        handles = AddTrackingControl(builder, scenario, offline=True)
        return RunMainLoop(scenario, diagram=builder.Build(), handles=handles, compiled=False)
    log = dict(log_path=log_path, overwrite=True) if log_path else {}
    return simulate(scenario, offline=True, engine=engine, **log)


def _Tick(calls, setup, repeat: int = 3000) -> float:
    samples = []
    for _ in range(repeat):
        setup()
        start = time.perf_counter_ns()
        calls["tick"]()
        samples.append(time.perf_counter_ns() - start)
    return float(np.median(samples)) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="puma560_spray_painting")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    scenario = LoadScenario(args.scenario)
    engines = ("simulator", "blocks' methods", "main_loop")
    walls: dict[str, list[float]] = {f"{e}, no log": [] for e in engines}
    walls.update({f"{e}, plan file's log": [] for e in ("simulator", "main_loop")})
    ticks = {"held": [], "new sample": []}
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "offline.mcap"
        for r in range(args.rounds):
            order = engines[r % 3 :] + engines[: r % 3]
            results = {}
            for engine in order:
                results[engine] = _Offline(scenario, engine)
                walls[f"{engine}, no log"].append(results[engine].wall_time)
            for engine in ("simulator", "main_loop")[:: 1 if r % 2 == 0 else -1]:
                walls[f"{engine}, plan file's log"].append(_Offline(scenario, engine, log).wall_time)
            for engine in engines[1:]:
                assert _Equal(results["simulator"], results[engine]), f"{engine} differs from the Simulator"
            calls = CompiledTickCalls(scenario, 1.0)
            ticks["held"].append(_Tick(calls, calls["setup"]))
            ticks["new sample"].append(_Tick(calls, calls["new"]))
    simulated = results["simulator"].simulated_time
    print(f"{args.scenario}: {simulated:.3f} s simulated offline, {args.rounds} alternating rounds, medians")
    base = statistics.median(walls["simulator, no log"])
    for name, values in walls.items():
        wall = statistics.median(values)
        print(f"  {name:<32} {wall:8.3f} s  real-time factor {simulated / wall:7.1f}  x{base / wall:6.1f}")
    print(
        "  the compiled tick as one call: "
        + ", ".join(f"{k} {statistics.median(v):.2f} µs" for k, v in ticks.items())
    )
    print("  every engine's run equal to the Simulator's, bit for bit")


if __name__ == "__main__":
    main()
