"""The MCAP log: a publishing sink at the edge of the diagram.

:class:`McapLogger` writes every block's signals at every tick, one protobuf
channel per block (``/path_source``, ``/speed_auto_regulation``, ...), fields
named after the paper's symbols as the blocks' signal layouts name them
(:mod:`sm_drake.log.protobuf_rows`: doubles and repeated doubles, booleans as
0/1, non-finite values as they are), their units in the channel's metadata;
``/robot`` holds the robot's true q and qdot. Log times are simulated time in
nanoseconds. It writes through
foxglove-sdk on a private ``foxglove.Context``; :func:`OpenMcapLog` opens the
file (never over an existing one unless asked) and writes the metadata
records ``constraints`` and ``scenario``, so the log explains itself.

Control blocks never touch files: only this sink does. ``simulate`` flushes
the writer every half second of simulated time and closes it whatever ends
the run, so a killed run loses at most the last half second; a log left
without its footer is read as far as it is whole by
:func:`~sm_drake.log.mcap_repair.RepairMcapLog`. A log is read back with
:func:`~sm_drake.log.mcap_reader.ReadSignalLog`.
"""

from __future__ import annotations

import bisect
import importlib.metadata
import logging
from collections.abc import Callable
from pathlib import Path

import foxglove
import numpy as np
import orjson
from mcap.records import Message
from mcap.stream_reader import StreamReader
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Multiplexer

from sm_drake.blocks.signals import SignalLayout
from sm_drake.errors import SmDrakeError
from sm_drake.files import CheckLogPath
from sm_drake.log.protobuf_rows import RowCodec

BATCH_TICKS = 200  # ticks serialised together (0.1 s at 0.5 ms)
# zstd without extra threads: on 2 cores, compression threads slow the
# simulation's own thread more than they save (measured: 6.6 s against 7.0 s).
# At zstd's level 1: the case study's plan with its 40 MB of messages 0.42-0.43 s against 0.48-0.72 s at
# the SDK's default level, for a file 5 % larger (15.7 against 15.0 MB); the online run 3.30 against
# 3.42 s (2026-12-24, medians of 3 alternating, twice for the plan; BENCHMARKS.md, "The compiled Main Loop").
WRITE_OPTIONS = dict(compression_threads=0, compression_level=1)


class McapLogger(LeafSystem):
    """Publishes vector signals every ``period`` to MCAP channels, one protobuf message per channel a tick.

    Args:
        context: the foxglove context the MCAP writer records (private to the run).
        layouts: channel name -> signal layout (a block's ``signal_layout``,
            the robot's state, or any vector's fields); one channel ``/<name>``
            each, its message ``sm_drake.<name>`` (:class:`RowCodec`), its
            units in the channel's metadata.
        period: publishing period, s (the algorithm period: every tick).

    One input port ``values``: every channel's vector, concatenated in the
    order of ``layouts`` (:func:`AddMcapLogger` feeds it through one C++
    ``Multiplexer``, so a tick costs one port evaluation however many
    channels). On its own the sink writes every tick as it comes: a diagram
    that closes its writer after the Simulator loses nothing, and two
    Simulators of one diagram never share a batch. An owner that writes what
    is pending whenever it flushes and at the end (:class:`RunLog`, the live
    view) lets ticks wait (:meth:`Batch`): each tick's vector is copied into a
    batch and encoded every ``BATCH_TICKS`` ticks, a whole batch per channel at
    once; :meth:`WritePending` writes what is left, and ``simulate`` calls it
    before every flush and at the end, whatever ends the run.

    The log is written in log-time order: the other sinks of the log (the 3D
    scene, a plan's samples) hand their messages to :meth:`Later`, and each
    batch writes them between its ticks, where their times fall. ``on_time``,
    if set (the live view's server), is told every time before the messages
    of that time go out, so a live client stamps each tick's messages with
    their own time.
    """

    def __init__(
        self,
        context: foxglove.Context,
        layouts: dict[str, SignalLayout],
        *,
        period: float,
    ):
        super().__init__()
        self.layouts = dict(layouts)
        self._codecs = {name: RowCodec(name, layout) for name, layout in self.layouts.items()}
        self._parts: dict[str, slice] = {}
        start = 0
        for name, layout in self.layouts.items():
            self._parts[name] = slice(start, start + layout.size)
            start += layout.size
        self._values = self.DeclareVectorInputPort("values", start)
        self._channels = {
            name: foxglove.Channel(
                f"/{name}",
                schema=foxglove.Schema(name=codec.name, encoding="protobuf", data=codec.schema),
                message_encoding="protobuf",
                context=context,
                metadata={"units": orjson.dumps(codec.layout.units).decode()},
            )
            for name, codec in self._codecs.items()
        }
        self._writes = {name: _BytesLog(channel) for name, channel in self._channels.items()}
        self._batch = np.empty((BATCH_TICKS, start))
        self._times = np.empty(BATCH_TICKS, dtype=np.int64)  # log times, ns
        self._seconds = np.empty(BATCH_TICKS)  # the same, as the simulator's times
        self._pending = 0
        self._later: list[tuple[int, Callable[[], None]]] = []  # (log time, the write), in time order
        self.on_time: Callable[[int], None] | None = None
        self.batch_ticks = 1  # ticks written at once: every tick, until an owner asks for batches (Batch)
        self._batched = False
        # Channels of this log's context for one kind of sink alone (ids): a topic the file records
        # once and the live view gets again and again has a channel of each (SceneLogger's).
        self.file_only: set[int] = set()
        self.live_only: set[int] = set()
        self._told = -1  # the last time given to on_time, ns
        # Every row written, kept in memory too: a logged run records once, not twice.
        self._kept: list[np.ndarray] = []
        self._kept_times: list[np.ndarray] = []
        self.DeclarePeriodicPublishEvent(period, 0.0, self._Publish)

    def _Publish(self, context):
        self.Record(context.get_time(), self._values.Eval(context))

    def Record(self, t: float, values) -> None:
        """One tick's ``values`` (every channel's vector, concatenated) at time ``t`` s, as the publish
        event records them: for a run computed without the Simulator (:mod:`sm_drake.run.main_loop`)."""
        row = self._pending
        self._seconds[row] = t
        self._times[row] = round(t * 1e9)
        self._batch[row] = values
        self._pending = row + 1
        if self._pending == self.batch_ticks:
            self.WritePending()

    def RecordMany(self, t: np.ndarray, values: np.ndarray) -> None:
        """:meth:`Record` of every row of ``values`` (ticks, every channel's size) at the times ``t`` s,
        the batches written where ticks recorded one by one would write them."""
        start, count = 0, len(t)
        while start < count:
            row = self._pending
            take = min(self.batch_ticks - row, count - start)
            stop = start + take
            self._seconds[row : row + take] = t[start:stop]
            self._times[row : row + take] = [round(t_k * 1e9) for t_k in t[start:stop].tolist()]
            self._batch[row : row + take] = values[start:stop]
            self._pending = row + take
            start = stop
            if self._pending == self.batch_ticks:
                self.WritePending()

    def Batch(self, ticks: int) -> None:
        """Lets up to ``ticks`` ticks (at most ``BATCH_TICKS``) wait to be written together, for an
        owner that calls :meth:`WritePending` at every flush and at the end; of two owners, the
        smaller batch holds."""
        ticks = max(1, min(int(ticks), BATCH_TICKS))
        self.batch_ticks = ticks if not self._batched else min(self.batch_ticks, ticks)
        self._batched = True

    def Recorded(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(tick times in s, channel name -> (ticks, size) rows) of everything written so far."""
        self.WritePending()
        t = np.concatenate(self._kept_times) if self._kept_times else np.zeros(0)
        rows = np.concatenate(self._kept) if self._kept else np.zeros((0, self._batch.shape[1]))
        return t, {name: rows[:, part] for name, part in self._parts.items()}

    def Later(self, log_time: int, write: Callable[[], None]) -> None:
        """Queues another sink's message of time ``log_time`` (ns): ``write()`` logs it, in time order
        with the rows, once the rows reach that time (or at the end, :meth:`WritePending`)."""
        if self._later and log_time < self._later[-1][0]:
            bisect.insort(self._later, (log_time, write), key=lambda item: item[0])
        else:
            self._later.append((log_time, write))

    def WritePending(self, *, everything: bool = False) -> None:
        """Encodes and writes the ticks copied since the last call, with the queued messages of the
        times they cover; with ``everything``, every queued message too (the end of a run)."""
        count, self._pending = self._pending, 0
        stamps = self._times[:count].copy()  # one array for every channel: its bytes made once
        times = stamps.tolist()
        encoded = []
        if count:
            self._kept_times.append(self._seconds[:count].copy())
            batch = self._batch[:count].copy()
            self._kept.append(batch)
            encoded = [
                (self._writes[name], self._codecs[name].Encode(batch[:, self._parts[name]], stamps))
                for name in self._channels
            ]
        later, i = self._later, 0
        for k, log_time in enumerate(times):
            while i < len(later) and later[i][0] < log_time:
                self._Tell(later[i][0])
                later[i][1]()
                i += 1
            self._Tell(log_time)
            for log, messages in encoded:
                log(messages[k], log_time, None)
        last = times[-1] if times else -1
        while i < len(later) and (everything or later[i][0] <= last):
            self._Tell(later[i][0])
            later[i][1]()
            i += 1
        del later[:i]

    def _Tell(self, log_time: int) -> None:
        if self.on_time is not None and log_time > self._told:
            self._told = log_time
            self.on_time(log_time)


def _BytesLog(channel: foxglove.Channel) -> Callable[[bytes, int, int | None], None]:
    """``channel``'s write of one message's bytes, ``(message, log time in ns, sink id or None)``: the
    SDK's own channel's where the channel has one (``Channel.base.log``, typed in foxglove-sdk's stubs),
    without the wrapper's checks of a message that is always bytes (1.0 against 1.6 µs a message;
    173 000 messages in the case study's plan)."""
    base = getattr(channel, "base", None)
    if base is not None and callable(getattr(base, "log", None)):
        return base.log
    return lambda message, log_time, sink_id: channel.log(message, log_time=log_time, sink_id=sink_id)


def OpenMcapLog(
    path: str | Path, context: foxglove.Context, *, overwrite: bool = False, leave_out: set[int] = frozenset()
):
    """Opens the MCAP file that records ``context``'s channels (but those of ids in ``leave_out``);
    returns the writer to close.

    Raises:
        LogExistsError: as :func:`CheckLogPath`.
    """
    CheckLogPath(path, overwrite=overwrite)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    options = foxglove.mcap.MCAPWriteOptions(**WRITE_OPTIONS)
    return foxglove.open_mcap(
        path,
        allow_overwrite=overwrite,
        context=context,
        writer_options=options,
        channel_filter=lambda channel: channel.id not in leave_out,
    )


class LogWriteError(SmDrakeError, OSError):
    """The log could not be written (a full disk, a lost device): what reached it is recoverable."""


class _WriteFailures(logging.Filter):
    """Keeps the first of the SDK's 'error logging message' warnings and drops the rest.

    The foxglove SDK reports a failed write once per message through Python's
    logging (thousands of lines a second on a full disk); the run's log says it
    once, at its next flush.
    """

    def __init__(self):
        super().__init__()
        self.first: str | None = None

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if not message.startswith("error logging message"):
            return True
        if self.first is None:
            self.first = message.removeprefix("error logging message: ")
        return False


class RunLog:
    """An open run log: the MCAP writer and the sink that batches the blocks' rows.

    Use as a context manager around the run (``with RunLog(...) as log``):
    it writes the metadata on entry, :meth:`Flush` writes the pending rows and
    flushes the file (``simulate`` calls it every 0.5 s of simulated time), and
    on exit, whatever ended the run, the pending rows are written and the file
    is closed. A write that fails raises :class:`LogWriteError` at the next
    flush, in one line: the file keeps what was written before it (recover it
    with ``sm-drake repair``), or is removed when nothing reached it.
    """

    def __init__(
        self,
        path,
        context,
        sink: McapLogger,
        constraint_names,
        scenario_yaml: str,
        *,
        overwrite=False,
        prefix: str = "",
    ):
        self.path = Path(path)
        self.context, self.sink = context, sink
        sink.Batch(BATCH_TICKS)  # this log writes what is pending at every flush and at its close
        self._failures = _WriteFailures()
        self._sdk_log = logging.getLogger("foxglove.log_sink_set")
        self._sdk_log.addFilter(self._failures)
        self._failed = False
        try:
            self.writer = OpenMcapLog(path, context, overwrite=overwrite, leave_out=sink.live_only)
        except BaseException:
            self._sdk_log.removeFilter(self._failures)
            raise
        try:
            WriteRunMetadata(self.writer, constraint_names, scenario_yaml, prefix=prefix)
        except BaseException as error:
            self._failed = True
            try:
                self.writer.close()
            except RuntimeError:
                pass  # the write that failed is the one to report
            finally:
                self._sdk_log.removeFilter(self._failures)
                self._Forget()
            if isinstance(error, RuntimeError):
                self._Fail(str(error))
            raise

    def Flush(self) -> None:
        self.sink.WritePending()
        try:
            self.writer.flush()
        except RuntimeError as error:
            self._Fail(str(error))
        if self._failures.first is not None:
            self._Fail(self._failures.first)

    def _Fail(self, reason: str) -> None:
        self._failed = True
        if "StorageFull" in reason or "No space left" in reason:
            reason = "no space left on the device"
        elif "I/O error" in reason:  # the SDK's words for a failed write: most often a full disk
            reason = f"{reason.split(': ')[-1]}; is the device full?"
        raise LogWriteError(
            f"the log {self.path} could not be written ({reason}): what reached it is recoverable with "
            f"sm-drake repair {self.path} (a file with nothing to recover is removed)"
        )

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc) -> bool:
        closing = None  # a failure found only now, while the run itself ended well
        try:
            try:
                if not self._failed:
                    self.sink.WritePending(everything=True)
            finally:  # closed even if the last rows cannot be written
                self.writer.close()
        except RuntimeError as error:
            closing = str(error)
        finally:
            self._sdk_log.removeFilter(self._failures)
        if not self._failed and (closing or self._failures.first):
            self._failed = True
            if exc[0] is None:
                try:
                    self._Fail(self._failures.first or closing)
                finally:
                    self._Forget()
        self._Forget()
        return False

    def _Forget(self) -> None:
        if self._failed and self.path.is_file() and not _HoldsAMessage(self.path):
            self.path.unlink()  # nothing to recover: no file left to block a rerun (never a device)


def _HoldsAMessage(path: Path) -> bool:
    """Whether the (possibly torn) MCAP file holds at least one whole message record."""
    try:
        with open(path, "rb") as f:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Message):
                    return True
    except Exception:  # a torn record, a bad CRC, no file: no further message
        return False
    return False


def WriteRunMetadata(
    writer, constraint_names: dict[str, tuple[str, ...]], scenario_yaml: str, *, prefix: str = ""
) -> None:
    """The metadata records that make a log explain itself.

    ``prefix``: the names' prefix of the scheme logged, when its diagram holds
    several (``AddTrackingControl(..., prefix=)``); written as the record
    ``scheme`` only when not ``""``: a log of one scheme has no such record.
    """
    writer.write_metadata(
        "constraints", {block: ",".join(names) for block, names in constraint_names.items()}
    )
    versions = {}
    for package in ("sm-drake", "drake", "numpy", "foxglove-sdk", "mcap"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    writer.write_metadata(
        "scenario", {"yaml": scenario_yaml, **{f"version.{k}": v for k, v in versions.items()}}
    )
    if prefix:
        writer.write_metadata("scheme", {"prefix": prefix})


def robot_layout(num_positions: int, num_velocities: int) -> SignalLayout:
    """The robot's state [q; qdot] as a channel's fields."""
    return SignalLayout([("q", num_positions, "rad"), ("qdot", num_velocities, "rad/s")])


def ChannelLayout(fields, size: int) -> SignalLayout:
    """A channel's layout from ``fields``: a SignalLayout, or a list of names (one scalar each) or of
    (name, size[, unit]) tuples, that must cover the ``size`` values of the port it logs.

    Raises:
        ValueError: the fields do not cover the port.
    """
    if isinstance(fields, SignalLayout):
        layout = fields
    else:
        layout = SignalLayout([(field, None) if isinstance(field, str) else tuple(field) for field in fields])
    if layout.size != size:
        raise ValueError(f"fields {list(layout.names)} hold {layout.size} values; the port has {size}")
    return layout


def AddMcapLogger(builder, context: foxglove.Context, channels: dict, *, period: float, name="mcap_log"):
    """Adds an :class:`McapLogger` of ``channels`` and connects them; returns it.

    ``channels``: channel name -> (a vector output port, its fields: see
    :func:`ChannelLayout`; ``None`` for a block's ``signals`` port, whose
    layout the block has). Each becomes the protobuf channel ``/<name>``.
    """
    layouts, ports = {}, {}
    for channel, (port, fields) in channels.items():
        if fields is None:
            fields = port.get_system().signal_layout
        layouts[channel] = ChannelLayout(fields, port.size())
        ports[channel] = port
    sink = builder.AddNamedSystem(name, McapLogger(context, layouts, period=period))
    values = builder.AddNamedSystem(f"{name}_values", Multiplexer([port.size() for port in ports.values()]))
    for i, port in enumerate(ports.values()):
        builder.Connect(port, values.get_input_port(i))
    builder.Connect(values.get_output_port(), sink.GetInputPort("values"))
    return sink
