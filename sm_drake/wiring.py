"""How the blocks' signals reach each other in a diagram, and the diagram drawn with their names.

Every block has one ``signals`` output (all its signals, one vector) and a
named output port per signal; inside the scheme each signal reaches its
destination through one Drake ``Demultiplexer`` per block, named
``<block>_signals`` (:class:`SignalWiring`). :func:`Graphviz` is Drake's
drawing of a diagram with those demultiplexers' outputs labelled by the
signals they carry (Drake names them ``y0``, ``y1``...).
"""

from __future__ import annotations

import re

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

SIGNALS = "_signals"  # a block's demultiplexer is named after it: <block>_signals


def DemultiplexedSignals(block) -> list[str]:
    """The signals of ``block`` its demultiplexer carries, in the order of its outputs (y0, y1...)."""
    layout = block.signal_layout
    return [name for name in layout.names if layout.sizes[name] > 0]


class SignalWiring:
    """Connects the blocks' signals through Drake's C++ ``Demultiplexer``, one per block.

    Every block also has a named output port per signal (a slice of its
    ``signals`` port, computed in Python); inside the scheme the same slices
    come from a demultiplexer on ``signals`` instead, which costs no Python
    call per port per tick (measured: docs/performance.md). The values, and
    when they are computed, are the same.
    """

    def __init__(self, builder: DiagramBuilder):
        self._builder = builder
        self._outputs: dict[int, dict[str, object]] = {}

    def Port(self, block, signal: str):
        """The output port carrying ``block``'s ``signal``."""
        key = id(block)
        if key not in self._outputs:
            sizes = block.signal_layout.sizes
            names = DemultiplexedSignals(block)
            demux = self._builder.AddNamedSystem(
                f"{block.get_name()}{SIGNALS}", Demultiplexer([sizes[name] for name in names])
            )
            self._builder.Connect(block.GetOutputPort("signals"), demux.get_input_port(0))
            self._outputs[key] = {name: demux.get_output_port(i) for i, name in enumerate(names)}
        return self._outputs[key][signal]

    def Connect(self, block, signal: str, destination) -> None:
        self._builder.Connect(self.Port(block, signal), destination)


def Graphviz(diagram, max_depth: int = 1) -> str:
    """``diagram.GetGraphvizString(max_depth)`` with every ``<block>_signals`` demultiplexer's
    outputs labelled by the signals they carry (``p_ref`` instead of ``y0``), so the drawing shows
    where each block's data goes. Only labels change: ports, edges and names are Drake's.
    """
    text = diagram.GetGraphvizString(max_depth=max_depth)
    systems = {system.get_name(): system for system in diagram.GetSystems()}
    for name, system in systems.items():
        block = systems.get(name[: -len(SIGNALS)]) if name.endswith(SIGNALS) else None
        if not isinstance(system, Demultiplexer) or not hasattr(block, "signal_layout"):
            continue
        start = text.find(f"name={name}\n")
        end = text.find("</TABLE>", start)
        if start < 0 or end < 0:
            continue
        node = text[start:end]
        for i, signal in enumerate(DemultiplexedSignals(block)):
            node = re.sub(rf'(<TD PORT="y{i}"[^>]*>)y{i}(</TD>)', rf"\g<1>{signal}\g<2>", node)
        text = text[:start] + node + text[end:]
    return text
