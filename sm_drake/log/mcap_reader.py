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

from sm_drake.errors import SmDrakeError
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
    times: dict[str, list[int]] = {}
    raw: dict[str, list[bytes]] = {}
    schemas: dict[str, object] = {}
    messages: dict[str, list[dict]] = {}
    units: dict[str, dict[str, str]] = {}
    has_scene = False
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            summary = reader.get_summary() if first and topics is None else None
            channel_count = len(summary.channels) if summary is not None else None
            # Whole, in the file's order: the reader's log-time merge costs more than the rest of the
            # reading. The first messages, in log-time order: it reads the chunks it needs, no more.
            for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=first):
                if channel.topic not in units:
                    units[channel.topic] = _Units(channel.metadata.get("units"))
                    has_scene = has_scene or channel.topic in ("/tf", "/scene", "/scene/static")
                elif first:
                    if len(units) == channel_count:
                        break
                    continue
                if channel.topic == "/robot_description":  # the robot's URDF, for Foxglove: not signals
                    continue
                if channel.message_encoding == "json":
                    messages.setdefault(channel.topic, []).append(orjson.loads(message.data))
                elif channel.message_encoding != "protobuf" or schema.name.startswith("foxglove."):
                    continue
                else:
                    raw.setdefault(channel.topic, []).append(message.data)
                    schemas[channel.topic] = schema
                times.setdefault(channel.topic, []).append(message.log_time)
        order = {topic: _TimeOrder(ts) for topic, ts in times.items()}
        channels = {}
        for topic, data in raw.items():
            columns = _Columns(schemas[topic], _Take(data, order[topic]))
            if columns is not None:  # a channel of other messages (nested ones, texts) is not signals
                channels[topic] = columns
            else:
                del times[topic]
        messages = {topic: _Take(data, order[topic]) for topic, data in messages.items()}
        times = {topic: _Take(ts, order[topic]) for topic, ts in times.items()}
    except Exception as error:  # the mcap library raises many kinds; one line for the user
        raise LogReadError(
            f"{path}: not a readable MCAP log ({type(error).__name__}: {error}); "
            f"if its run was killed, try sm-drake repair {path}"
        ) from None
    times = {t: np.array(v, dtype=np.int64) for t, v in times.items()}
    return SignalLog(metadata, times, channels, messages, units, has_scene)


def _Units(text: str | None) -> dict[str, str]:
    """A channel's ``units`` metadata (JSON: field -> unit); {} when absent or not that."""
    try:
        units = orjson.loads(text) if text else {}
    except orjson.JSONDecodeError:
        return {}
    return {str(k): str(v) for k, v in units.items()} if isinstance(units, dict) else {}


def _TimeOrder(times: list[int]) -> np.ndarray | None:
    """The permutation that sorts one channel's messages by log time (stable); None if they are."""
    t = np.array(times, dtype=np.int64)
    return None if np.all(t[1:] >= t[:-1]) else np.argsort(t, kind="stable")


def _Take(items: list, order: np.ndarray | None) -> list:
    return items if order is None else [items[i] for i in order]


def _Columns(schema, data: list[bytes]) -> dict[str, np.ndarray] | None:
    """A protobuf channel's messages as arrays: all at once for flat messages of doubles, else one
    message at a time with the protobuf runtime; None if they are not numbers of fixed sizes."""
    codec = RowCodec.Reading(schema.name, schema.data, data[0])
    columns = codec.Decode(data) if codec is not None else None
    if columns is not None:
        return columns
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    message_class = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    decoded = [message_class.FromString(m) for m in data]
    names = [field.name for field in message_class.DESCRIPTOR.fields if field.message_type is None]
    try:
        return {name: np.array([getattr(m, name) for m in decoded], dtype=float) for name in names}
    except (TypeError, ValueError):
        return None
