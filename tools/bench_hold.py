"""Where a block's previous-tick values can live: its own Python update, or a C++ system.

Seven blocks in a chain of 28 held values each, 1 s at 0.5 ms, CPU time per
tick, the four variants alternating for --rounds rounds (medians):

- ``python``: the block's discrete state, stored by its Python periodic update
  (what every block of sm_drake does);
- ``vector ZOH``: a C++ ``ZeroOrderHold`` of the vector (which starts at zero,
  whatever the block's initial state);
- ``abstract ZOH``: a C++ ``ZeroOrderHold`` of an abstract ``BasicVector``
  (the only ZeroOrderHold with an initial value other than zero);
- ``LinearSystem``: a C++ discrete ``LinearSystem`` x+ = 0 x + I u, y = I x
  (an initial value through ``configure_default_state``).

Then it shows what the LinearSystem does to values it should only copy.

    .venv/bin/python tools/bench_hold.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LinearSystem, ZeroOrderHold

T, SIZE, BLOCKS = 0.0005, 28, 7


class Block(LeafSystem):
    """x_next = x + 1, the previous x held by the block itself or read from a hold."""

    def __init__(self, hold: str):
        super().__init__()
        self.hold = hold
        if hold == "python":
            self._x = self.DeclareDiscreteState(np.ones(SIZE))
            self._out = self.DeclareVectorOutputPort("x_next", SIZE, self._Calc, {self.xd_ticket()})
            self.DeclarePeriodicDiscreteUpdateEvent(T, 0.0, self._Update)
        elif hold == "abstract ZOH":
            self._in = self.DeclareAbstractInputPort("x", Value(BasicVector(SIZE)))
            self._out = self.DeclareAbstractOutputPort(
                "x_next",
                lambda: Value(BasicVector(SIZE)),
                self._CalcAbstract,
                {self.all_input_ports_ticket()},
            )
        else:
            self._in = self.DeclareVectorInputPort("x", SIZE)
            self._out = self.DeclareVectorOutputPort(
                "x_next", SIZE, self._Calc, {self.all_input_ports_ticket()}
            )

    def _Calc(self, context, output):
        x = context.get_discrete_state(self._x).value() if self.hold == "python" else self._in.Eval(context)
        output.SetFromVector(x + 1.0)

    def _CalcAbstract(self, context, output):
        output.get_mutable_value().SetFromVector(self._in.Eval(context).value() + 1.0)

    def _Update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._x)[:] = self._out.Eval(context)


def Delay(initial):
    n = len(initial)
    delay = LinearSystem(np.zeros((n, n)), np.eye(n), np.eye(n), np.zeros((n, n)), T)
    delay.configure_default_state(initial)
    return delay


def PerTick(hold: str) -> float:
    builder = DiagramBuilder()
    for _ in range(BLOCKS):
        block = builder.AddSystem(Block(hold))
        if hold == "abstract ZOH":
            memory = builder.AddSystem(ZeroOrderHold(T, Value(BasicVector(np.ones(SIZE)))))
        elif hold == "vector ZOH":
            memory = builder.AddSystem(ZeroOrderHold(T, SIZE))
        elif hold == "LinearSystem":
            memory = builder.AddSystem(Delay(np.ones(SIZE)))
        else:
            continue
        builder.Connect(block.get_output_port(), memory.get_input_port())
        builder.Connect(memory.get_output_port(), block.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    start = time.process_time()
    simulator.AdvanceTo(1.0)
    return (time.process_time() - start) / (1.0 / T) * 1e6


def LinearSystemCopies(values) -> np.ndarray:
    """What one tick of the LinearSystem hold returns for ``values``."""
    delay = Delay(np.zeros(len(values)))
    context = delay.CreateDefaultContext()
    delay.get_input_port().FixValue(context, np.asarray(values, dtype=float))
    return delay.EvalUniquePeriodicDiscreteUpdate(context).get_vector().value().copy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    variants = ("python", "vector ZOH", "abstract ZOH", "LinearSystem")
    times = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name in variants:
            times[name].append(PerTick(name))
    for name in variants:
        print(f"{name:13s} {statistics.median(times[name]):6.1f} us CPU per tick ({BLOCKS} blocks of {SIZE})")
    print("LinearSystem hold of [-0.0, 1.0]:", LinearSystemCopies([-0.0, 1.0]), "(the sign of zero is lost)")
    print(
        "LinearSystem hold of [inf, 1.0]: ",
        LinearSystemCopies([np.inf, 1.0]),
        "(0 * inf reaches every value)",
    )


if __name__ == "__main__":
    main()
