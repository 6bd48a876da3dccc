"""Reading an MCAP log back: its metadata and its signal channels as arrays (:func:`ReadSignalLog`).

What ``sm-drake figures``, ``sm-drake layout``, a plan's loader and the tests read
of a log; the channels are those :class:`~sm_drake.log.mcap_log.McapLogger`
writes (docs/log.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import orjson
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap.records import Channel, Schema

from sm_drake.errors import SmDrakeError
from sm_drake.log.mcap_chunks import ChannelMessages, ReadChunkedMessages
from sm_drake.log.protobuf_rows import RowCodec


class LogReadError(SmDrakeError, RuntimeError):
    """A log cannot be read as an sm-drake log."""


@dataclass
class SignalLog:
    """The metadata records and the signal channels of an MCAP log."""

    metadata: dict[str, dict[str, str]]  # record name -> its keys and values
    times: dict[str, np.ndarray]  # topic -> log times, ns
    channels: dict[str, dict[str, np.ndarray]]  # protobuf topic -> field -> (messages,) or (messages, size)
    messages: dict[str, list[dict]]  # JSON topic (a plan's samples) -> decoded messages
    units: dict[str, dict[str, str]] = field(
        default_factory=dict
    )  # topic -> field -> unit (channel metadata)
    has_scene: bool = False  # whether the log has /tf or /scene (foxglove's schemas, not read here)


def ReadSignalLog(path: str | Path, topics: list[str] | None = None, *, first: bool = False) -> SignalLog:
    """Reads the metadata and the signal channels (of ``topics``, or all) of an MCAP log, CRCs checked.

    A channel of flat protobuf messages of doubles (:class:`~sm_drake.log.mcap_log.McapLogger`'s)
    comes out as arrays, one per field; a JSON channel as its decoded
    messages; /tf and /scene (read them with a protobuf reader) and /robot_description are skipped.
    With ``first``, only each channel's first message is read (what a
    channel holds, its sizes and units; the reading stops once every channel
    has given one).

    Raises:
        LogReadError: no such file, or not a whole MCAP file (one line; a log whose run was
            killed reads after ``sm-drake repair``).
    """
    path = Path(path)
    if not path.is_file():
        raise LogReadError(f"no log {path}")
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            summary = reader.get_summary()
            if first or summary is None or not summary.chunk_indexes:
                read = _ReadByMessage(reader, summary, topics, first=first)
            else:  # the whole log, the chunks in bulk (the library's reader makes an object of every
                # record: seconds for a whole log)
                read = ReadChunkedMessages(f, summary, topics)
        has_scene = any(topic in ("/tf", "/scene", "/scene/static") for topic in read)
        units = {topic: _Units(messages.channel.metadata.get("units")) for topic, messages in read.items()}
        times, channels, messages = {}, {}, {}
        for topic, read_messages in read.items():
            channel, schema = read_messages.channel, read_messages.schema
            if topic == "/robot_description":  # the robot's URDF, for Foxglove: not signals
                continue
            order = _TimeOrder(read_messages.times)
            if channel.message_encoding == "json":
                messages[topic] = _Take([orjson.loads(m) for m in read_messages.Messages()], order)
            elif (
                channel.message_encoding != "protobuf"
                or schema is None
                or schema.name.startswith("foxglove.")
            ):
                continue
            else:
                columns = _Columns(schema, read_messages, order)
                if columns is None:  # a channel of other messages (nested ones, texts) is not signals
                    continue
                channels[topic] = columns
            times[topic] = read_messages.times if order is None else read_messages.times[order]
    except Exception as error:  # the mcap library raises many kinds; one line for the user
        raise LogReadError(
            f"{path}: not a readable MCAP log ({type(error).__name__}: {error}); "
            f"if its run was killed, try sm-drake repair {path}"
        ) from None
    return SignalLog(metadata, times, channels, messages, units, has_scene)


def _Units(text: str | None) -> dict[str, str]:
    """A channel's ``units`` metadata (JSON: field -> unit); {} when absent or not that."""
    try:
        units = orjson.loads(text) if text else {}
    except orjson.JSONDecodeError:
        return {}
    return {str(k): str(v) for k, v in units.items()} if isinstance(units, dict) else {}


def _ReadByMessage(reader, summary, topics, *, first: bool) -> dict[str, ListedMessages]:
    """The messages by the library's reader, one at a time: for a log without chunk indexes, and for
    ``first`` (each channel's first message, in log-time order: it reads the chunks it needs, no more)."""
    channel_count = len(summary.channels) if first and topics is None and summary is not None else None
    read: dict[str, ListedMessages] = {}
    # Whole, in the file's order: the reader's log-time merge costs more than the rest of the reading.
    for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=first):
        if channel.topic not in read:
            read[channel.topic] = ListedMessages(channel, schema, [], [])
        elif first:
            if len(read) == channel_count:
                break
            continue
        read[channel.topic].data.append(message.data)
        read[channel.topic].log_times.append(message.log_time)
    return read


@dataclass
class ListedMessages:
    """One channel's messages as the library's reader gives them, one bytes each (read as
    :class:`~sm_drake.log.mcap_chunks.ChannelMessages`, which holds them in one buffer)."""

    channel: Channel
    schema: Schema | None
    data: list[bytes]
    log_times: list[int]

    @property
    def times(self) -> np.ndarray:
        return np.array(self.log_times, dtype=np.int64)

    @property
    def lengths(self) -> np.ndarray:
        return np.fromiter(map(len, self.data), np.int64, len(self.data))

    def First(self) -> bytes:
        return self.data[0]

    def Messages(self) -> list[bytes]:
        return self.data

    def Rows(self, width: int) -> np.ndarray:
        rows = b"".join([m[:width].ljust(width, b"\0") for m in self.data])
        return np.frombuffer(rows, np.uint8).reshape(len(self.data), width)


def _TimeOrder(t: np.ndarray) -> np.ndarray | None:
    """The permutation that sorts one channel's messages by log time (stable); None if they are."""
    return None if np.all(t[1:] >= t[:-1]) else np.argsort(t, kind="stable")


def _Take(items: list, order: np.ndarray | None) -> list:
    return items if order is None else [items[i] for i in order]


def _Columns(
    schema, read: ChannelMessages | ListedMessages, order: np.ndarray | None
) -> dict[str, np.ndarray] | None:
    """A protobuf channel's messages as arrays, in log-time ``order``: all at once for flat messages of
    doubles, else one message at a time with the protobuf runtime; None if they are not numbers of
    fixed sizes."""
    codec = RowCodec.Reading(schema.name, schema.data, read.First())
    columns = codec.DecodeRows(read.Rows(codec.width), read.lengths) if codec is not None else None
    if columns is not None:
        return columns if order is None else {name: values[order] for name, values in columns.items()}
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    message_class = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    decoded = [message_class.FromString(m) for m in _Take(read.Messages(), order)]
    names = [field.name for field in message_class.DESCRIPTOR.fields if field.message_type is None]
    try:
        return {name: np.array([getattr(m, name) for m in decoded], dtype=float) for name in names}
    except (TypeError, ValueError):
        return None
