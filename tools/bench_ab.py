"""A/B timing: this checkout against another one, per simulated tick, side by side.

Each measurement is a fresh process that simulates the paper's scenario for
4 s (``--offline``: against the integrator robot) after a warm-up run and
prints the CPU time of the run per tick (on this shared machine wall time
also counts other tenants); the two checkouts alternate, so what noise is
left hits both alike.
How BENCHMARKS.md measured each change to the tick:

    git worktree add /tmp/before <revision before the change>
    .venv/bin/python tools/bench_ab.py /tmp/before [--offline] [--log] [--runs 3]
    git worktree remove /tmp/before
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ONE_RUN = """
import sys, time, types, warnings
warnings.simplefilter("ignore")
try:  # the run loop and the loader, wherever the checkout's layout keeps them
    import sm_drake.run.simulate as simulate
    from sm_drake.load import LoadScenario
except ImportError:  # an older checkout: sm_drake/apps/simulate.py or sm_drake/simulate.py
    try:
        import sm_drake.apps.simulate as simulate
    except ImportError:
        import sm_drake.simulate as simulate
    from sm_drake.scenario import LoadScenario
scenario = LoadScenario(overrides=["simulation.duration_max=4.0", "simulation.trap_time=0"])
offline = sys.argv[1] == "offline"
log = dict(log_path=sys.argv[2], overwrite=True) if len(sys.argv) > 2 else {}
simulate.simulate(scenario, offline=offline, **log)  # warm-up
# The run's own timer reads CPU time instead of wall time: steal and other tenants count less.
simulate.time = types.SimpleNamespace(perf_counter=time.process_time)
result = simulate.simulate(scenario, offline=offline, **log)
print(simulate.__file__, result.wall_time / len(result.t) * 1e6)
"""


def PerTick(checkout: Path, offline: bool, log: Path | None = None) -> float:
    """CPU us per tick of one run of ``checkout``'s sm_drake (imported first through PYTHONPATH),
    writing its MCAP log to ``log`` if given."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    mode = ["offline" if offline else "online", *([str(log)] if log else [])]
    # In the checkout's folder: ``python -c`` puts the current folder first on sys.path.
    out = subprocess.run(
        [sys.executable, "-c", ONE_RUN, *mode],
        env=env,
        cwd=checkout,
        capture_output=True,
        text=True,
        check=True,
    )
    where, per_tick = out.stdout.split()[-2:]
    if not Path(where).resolve().is_relative_to(checkout.resolve()):
        raise SystemExit(f"bench_ab: {checkout} ran sm_drake from {where}, not its own")
    return float(per_tick)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("before", type=Path, help="the other checkout (e.g. a git worktree)")
    parser.add_argument("--after", type=Path, default=ROOT, help="the checkout to compare (default: this)")
    parser.add_argument("--offline", action="store_true", help="time the offline run (no plant)")
    parser.add_argument("--log", action="store_true", help="time the run with its MCAP log")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    times = {"before": [], "after": []}
    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder) / "bench_ab.mcap" if args.log else None
        for _ in range(args.runs):
            times["before"].append(PerTick(args.before, args.offline, log))
            times["after"].append(PerTick(args.after, args.offline, log))
    for name, values in times.items():
        print(f"{name:7s} {statistics.median(values):7.1f} us CPU per tick  {[round(v) for v in values]}")


if __name__ == "__main__":
    main()
