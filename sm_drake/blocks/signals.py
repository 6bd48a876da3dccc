"""Named layouts of the flat signal vectors the blocks publish.

Every block of Fig. 1 computes all of one tick's values in a single vector
output port ``signals`` (Drake caches it, so the block's other output ports
and its update event read it without recomputing). A :class:`SignalLayout`
names the slices of that vector after the paper's symbols, with their units,
so recorders and loggers can unpack it without knowing the block; and every
signal is also an output port of its own name (:class:`TickSystem`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem


class SignalLayout:
    """An ordered list of named signals, each a slice of one flat vector.

    Args:
        fields: (name, size) or (name, size, unit) in vector order; size
            ``None`` is a scalar, an integer a vector of that length
            (possibly 1 or 0); unit a text such as ``"m/s"`` (``"1"``: none).
    """

    def __init__(self, fields: Sequence[tuple[str, int | None] | tuple[str, int | None, str]]):
        fields = [(*field, "")[:3] for field in fields]
        self.names: tuple[str, ...] = tuple(name for name, _, _ in fields)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"duplicate signal names in {self.names}")
        self.sizes: dict[str, int] = {}
        self.units: dict[str, str] = {name: unit for name, _, unit in fields}
        self.scalars: frozenset[str] = frozenset(name for name, size, _ in fields if size is None)
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size, _ in fields:
            size = 1 if size is None else size
            if size < 0:
                raise ValueError(f"signal {name!r} has negative size {size}")
            self.sizes[name] = size
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start

    def __contains__(self, name: str) -> bool:
        return name in self.slices

    def unpack(self, vector: np.ndarray) -> dict[str, np.ndarray | float]:
        """name -> value, along the last axis (so rows of vectors unpack to columns).

        A scalar signal comes out as a float from one vector, or as a 1-D
        array from rows of vectors.
        """
        out: dict[str, np.ndarray | float] = {}
        for name in self.names:
            value = vector[..., self.slices[name]]
            if name in self.scalars:
                value = value[..., 0]
                out[name] = float(value) if value.ndim == 0 else value
            else:
                out[name] = value
        return out


class TickSystem(LeafSystem):
    """Base of the blocks of Fig. 1: one tick of the appendix Main Loop.

    A block computes all of tick k's values in its cached ``signals`` output
    port, from its discrete state (what it kept from tick k-1) and its inputs
    (this tick's values upstream). Every signal of its layout is also an
    output port of the signal's name (a slice of ``signals``; unconnected, it
    costs nothing), and its periodic update stores the part of ``signals`` it
    needs at tick k+1. So a change upstream reaches every block downstream
    within the same tick, as in the Main Loop; only the states break the loop.
    """

    def _DeclareSignals(self, layout: SignalLayout, calc, prerequisites=None, port_names=None) -> None:
        """Declares the ``signals`` port, then one output port per signal.

        ``calc(context, s)`` fills the numpy vector s. ``port_names`` renames the
        port of a signal whose name the block gives to another port.
        """
        self.signal_layout = layout
        self._prerequisites = prerequisites or {self.xd_ticket(), self.all_input_ports_ticket()}

        def fill(context, output):
            calc(context, output.get_mutable_value())

        self._signals_port = self.DeclareVectorOutputPort(
            "signals", layout.size, fill, prerequisites_of_calc=self._prerequisites
        )
        port_names = port_names or {}
        self.signal_ports: dict[str, str] = {name: port_names.get(name, name) for name in layout.names}
        for name, port in self.signal_ports.items():
            self._DeclareSignalOutput(port, name)

    def _DeclareSignalOutput(self, name: str, signal: str | None = None):
        """An output port ``name`` that is the slice ``signal`` (default: the same name) of signals."""
        part = self.signal_layout.slices[signal or name]
        signals = self._signals_port

        def calc(context, output):
            output.SetFromVector(signals.Eval(context)[part])

        return self.DeclareVectorOutputPort(
            name, part.stop - part.start, calc, prerequisites_of_calc=self._prerequisites
        )

    def signals(self, context) -> np.ndarray:
        """This tick's signal vector (laid out by ``signal_layout``)."""
        return self._signals_port.Eval(context)
