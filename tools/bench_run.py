"""Wall time and real-time factor of a whole scenario run, with and without the MCAP log.

Run:  .venv/bin/python tools/bench_run.py [--scenario NAME] [--runs 5]

Each run builds the diagram and simulates the scenario to its end (all
blocks at 0.5 ms, the continuous plant, every signal recorded every tick:
in Drake's in-memory logs, or in the MCAP log instead); runs alternate
without and with the MCAP log (written to a temporary file), so both are
measured side by side. One warm-up run is not counted. Prints each run and
the medians. Numbers are for the docs, not tests.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate
from sm_drake.scenario import DEFAULT_SCENARIO


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO)
    parser.add_argument("--runs", type=int, default=5, help="timed runs of each kind (default: %(default)s)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    scenario = LoadScenario(args.scenario, args.overrides)
    simulate(scenario)  # warm-up: imports, caches
    walls: dict[str, list[float]] = {"no log": [], "MCAP log": []}
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bench.mcap"
        for i in range(args.runs):
            for kind in walls:
                result = simulate(scenario, log_path=log if kind == "MCAP log" else None, overwrite=True)
                walls[kind].append(result.wall_time)
                size = f", log {log.stat().st_size / 1e6:.1f} MB" if kind == "MCAP log" else ""
                print(
                    f"run {i + 1} {kind:>8}: {result.simulated_time:.3f} s simulated ({len(result.t)} ticks) "
                    f"in {result.wall_time:.2f} s, real-time factor {result.real_time_factor:.2f}{size}"
                )
    ticks = len(result.t)
    for kind, values in walls.items():
        median = statistics.median(values)
        print(
            f"median {kind:>8}: {median:.2f} s wall, real-time factor {result.simulated_time / median:.2f}, "
            f"{median / ticks * 1e6:.0f} us per tick"
        )
    ratio = statistics.median(walls["MCAP log"]) / statistics.median(walls["no log"])
    print(f"MCAP log / no log: {ratio:.2f}")


if __name__ == "__main__":
    main()
