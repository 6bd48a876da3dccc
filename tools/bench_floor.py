"""The floor under sm-drake's tick: the same runs with the blocks' arithmetic taken out.

Runs the paper's scenario for 2 s online, online with the MCAP log, and
offline, first as shipped, then with every block's tick computation replaced
by one that only reads its inputs and writes zeros (the joint controller's
too). What is left is what no faster arithmetic can remove: Drake's Python
dispatch of the blocks, the plant's integration, the loggers, the run loop.
Medians of --runs runs per row, side by side in one process.

    .venv/bin/python tools/bench_floor.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import warnings
from pathlib import Path

from sm_drake.blocks.joint_controller import JointController
from sm_drake.blocks.kinematic_controller import KinematicController
from sm_drake.blocks.path_conditioning import PathConditioning
from sm_drake.blocks.path_source import PathSource
from sm_drake.blocks.redundancy_resolution import RedundancyResolution
from sm_drake.blocks.sensor_hold import SensorHold
from sm_drake.blocks.speed_auto_regulation import SpeedAutoRegulation
from sm_drake.blocks.spray_gun import SprayGun
from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate

BLOCKS = (PathSource, SpeedAutoRegulation, PathConditioning, KinematicController, RedundancyResolution)
BLOCKS += (SensorHold, SprayGun)
RUNS = {"online": {}, "online, MCAP log": {"log": True}, "offline": {"offline": True}}


def PerTick(runs: int, log: bool = False, offline: bool = False) -> float:
    """Median wall time per simulated tick, us."""
    scenario = LoadScenario(overrides=["simulation.duration_max=2.0", "simulation.trap_time=0"])
    out = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as folder:
            result = simulate(scenario, log_path=Path(folder) / "run.mcap" if log else None, offline=offline)
        out.append(result.wall_time / len(result.t) * 1e6)
    return statistics.median(out)


def RemoveArithmetic() -> None:
    """Every block's tick computation becomes: read the inputs, write zeros."""

    def hollow(self, context, s):
        for i in range(self.num_input_ports()):
            self.get_input_port(i).Eval(context)
        s[:] = 0.0

    for block in BLOCKS:
        block._CalcSignals = hollow
    JointController._Update = lambda self, context, discrete_state: None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # hollow blocks leave q0's warnings aside
    shipped = {name: PerTick(args.runs, **options) for name, options in RUNS.items()}
    RemoveArithmetic()
    hollow = {name: PerTick(args.runs, **options) for name, options in RUNS.items()}
    print("| run | us per tick | with no arithmetic | the floor's real-time factor |")
    print("|---|---|---|---|")
    for name in RUNS:
        print(f"| {name} | {shipped[name]:.0f} | {hollow[name]:.0f} | {500 / hollow[name]:.1f} |")


if __name__ == "__main__":
    main()
