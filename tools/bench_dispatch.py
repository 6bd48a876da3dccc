"""What one Python LeafSystem costs Drake's Simulator per 0.5 ms tick, before any arithmetic.

Builds chains of trivial Python LeafSystems shaped like the blocks of Fig. 1
(a periodic discrete update, a ``signals`` output, inputs read from the
previous block) and times 1 s of simulation. The differences between rows
are the constants that bound sm-drake's control tick: the cost of a Python
update callback, of a Python output calculation, of a connection through a
Python slice port and through Drake's C++ Demultiplexer, of a monitor, of a
VectorLogSink. Medians of --runs runs, side by side in one process.

    .venv/bin/python tools/bench_dispatch.py [--runs 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput

T = 0.0005  # the algorithm period, s
BLOCKS = 7  # the blocks computed every tick (path source, SAA, PCA, KC, RRS, sensors, spray gun)
INPUTS = 2  # inputs per block read from the previous one


class Block(LeafSystem):
    """A block with no arithmetic: reads its inputs, fills ``signals``, keeps nothing."""

    def __init__(self, inputs: int, slices: int, read_signals: bool):
        super().__init__()
        self.DeclareDiscreteState(10)
        self._inputs = [self.DeclareVectorInputPort(f"u{i}", 3) for i in range(inputs)]
        self._signals = self.DeclareVectorOutputPort(
            "signals", 10, self._Calc, prerequisites_of_calc={self.xd_ticket(), self.all_input_ports_ticket()}
        )
        for k in range(slices):
            self.DeclareVectorOutputPort(
                f"y{k}",
                3,
                lambda context, output: output.SetFromVector(self._signals.Eval(context)[:3]),
                prerequisites_of_calc={self.xd_ticket(), self.all_input_ports_ticket()},
            )
        self._read = read_signals
        self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._Update)

    def _Calc(self, context, output):
        for port in self._inputs:
            port.Eval(context)
        output.get_mutable_value()[:] = 0.0

    def _Update(self, context, discrete_state):
        if self._read:
            self._signals.Eval(context)


def Tick(*, read_signals=True, wiring=None, monitor=False, loggers=False) -> float:
    """Wall time per simulated tick, us, of BLOCKS chained blocks."""
    builder = DiagramBuilder()
    inputs = INPUTS if wiring else 0
    previous = None
    first = None
    for i in range(BLOCKS):
        block = builder.AddSystem(
            Block(inputs if i else 0, INPUTS if wiring == "python" else 0, read_signals)
        )
        first = first or block
        if previous is not None and wiring:
            for j in range(INPUTS):
                builder.Connect(previous[j], block.get_input_port(j))
        if wiring == "python":
            previous = [block.GetOutputPort(f"y{j}") for j in range(INPUTS)]
        elif wiring == "demux":
            demux = builder.AddSystem(Demultiplexer([3] * INPUTS + [10 - 3 * INPUTS]))
            builder.Connect(block.GetOutputPort("signals"), demux.get_input_port(0))
            previous = [demux.get_output_port(j) for j in range(INPUTS)]
        if loggers:
            LogVectorOutput(block.GetOutputPort("signals"), builder, publish_period=T)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if monitor:
        context = first.GetMyContextFromRoot(simulator.get_context())
        nothing = EventStatus.DidNothing()

        def watch(root_context):
            context.get_discrete_state(0)  # one read, as a monitor that checks something
            return nothing

        simulator.set_monitor(watch)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(1.0)
    return (time.perf_counter() - start) / (1.0 / T) * 1e6


ROWS = [
    ("empty updates", dict(read_signals=False)),
    ("+ each update evaluates its Python `signals` calc", dict()),
    ("+ 2 inputs per block through Python slice ports", dict(wiring="python")),
    ("  the same 2 inputs through C++ Demultiplexers instead", dict(wiring="demux")),
    ("  + a Python monitor (called every step)", dict(wiring="demux", monitor=True)),
    ("  + a VectorLogSink per block", dict(wiring="demux", loggers=True)),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    times = {label: [] for label, _ in ROWS}
    for _ in range(args.runs):
        for label, options in ROWS:  # interleaved: the machine's noise hits every row alike
            times[label].append(Tick(**options))
    print(f"{BLOCKS} chained Python LeafSystems at 0.5 ms, us per tick (median of {args.runs}):")
    print("| diagram | us per tick |")
    print("|---|---|")
    for label, _ in ROWS:
        print(f"| {label} | {statistics.median(times[label]):.1f} |")


if __name__ == "__main__":
    main()
