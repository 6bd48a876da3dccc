"""A signal layout's rows as protobuf messages: the schema, a batch encoder, a decoder.

One channel's message is a flat proto3 message of the layout's signals in
order, field numbers from 1: a scalar signal is ``double``, a vector one
``repeated double`` (packed, written only if it holds a value), booleans
0/1 as every value; then, numbered after them, ``timestamp``, a
``google.protobuf.Timestamp``: the message's time, the log time of its tick
(Foxglove's name and type for a message's time; Foxglove reads it as a time
``{sec, nsec}``). Foxglove and any protobuf reader decode it from the
FileDescriptorSet the channel's schema carries (google/protobuf/timestamp.proto
included: Foxglove's readers take no file from elsewhere); non-finite values
are kept as they are (an infinite bound stays infinite).

The messages of one layout all have the same bytes but for the values and
the time, so :class:`RowCodec` writes a whole batch of rows with one numpy
structured array (the tags and lengths filled once, the values copied column
by column) instead of a Python pass per message, and appends each row's time,
a few bytes computed once per batch for every channel (:func:`StampBytes`);
it reads them back the same way. Values are copied, never converted: the
doubles of the log are the doubles of the run, bit for bit. Logs written
before the time was a field (no ``timestamp`` in the schema) read as they did.
"""

from __future__ import annotations

import re

import numpy as np
from google.protobuf import descriptor_pb2, timestamp_pb2

from sm_drake.blocks.signals import SignalLayout

PACKAGE = "sm_drake"
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_FIXED64, _LENGTH_DELIMITED = 1, 2
TIMESTAMP = "timestamp"  # the field of a message's time, after the layout's
_TIMESTAMP_TYPE = ".google.protobuf.Timestamp"
_TIMESTAMP_FILE = descriptor_pb2.FileDescriptorProto()
timestamp_pb2.DESCRIPTOR.CopyToProto(_TIMESTAMP_FILE)
_NS = 1_000_000_000
# A Timestamp's bytes after its tag, from 0 to 2**63 ns: its length, then the key and varint (5 bytes at
# most) of each of seconds and nanos, each written only when not 0 (proto3).
_STAMP_WIDTH = 13


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def CheckName(name: str, what: str) -> None:
    """A channel or field name must be a protobuf identifier (letters, digits, _; not a digit first)."""
    if not _IDENTIFIER.match(name):
        raise ValueError(f"{what} {name!r} is not an identifier (letters, digits and _, not a digit first)")


class RowCodec:
    """The protobuf message ``sm_drake.<name>`` of ``layout``'s rows.

    Args:
        name: the message's name (the channel's, without the slash).
        layout: the signals, each a field of its name.
        timestamp: whether the message has the field ``timestamp`` after the
            layout's (the log's messages have it; a log whose messages lack
            it is read with ``False``).

    Raises:
        ValueError: a name is not a protobuf identifier, or a signal is named ``timestamp``.
    """

    def __init__(self, name: str, layout: SignalLayout, *, timestamp: bool = True):
        CheckName(name, "channel name")
        for field in layout.names:
            CheckName(field, f"field name of channel {name!r}:")
        if timestamp and TIMESTAMP in layout.names:
            raise ValueError(
                f"field name of channel {name!r}: {TIMESTAMP!r} is the message's time; "
                "name the signal otherwise"
            )
        self.name = f"{PACKAGE}.{name}"
        self.layout = layout
        self.timestamp = timestamp
        self.schema = self._FileDescriptorSet(name, layout, timestamp)
        # The wire bytes: per field its tag (and length), then its doubles, little-endian.
        names, formats, offsets, self._headers = [], [], [], []
        offset = 0
        for number, field in enumerate(layout.names, start=1):
            size = layout.sizes[field]
            if field in layout.scalars:
                header = _varint(number << 3 | _FIXED64)
            elif size > 0:
                header = _varint(number << 3 | _LENGTH_DELIMITED) + _varint(8 * size)
            else:
                continue  # proto3 writes no empty repeated field
            names += [f"h{number}", field]
            formats += [f"V{len(header)}", "<f8" if field in layout.scalars else ("<f8", (size,))]
            offsets += [offset, offset + len(header)]
            offset += len(header) + 8 * size
            self._headers.append((f"h{number}", np.void(header)))
        # Without its time, a message is the values alone: the dtype's first bytes.
        self._bare = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})
        if timestamp:  # the time's tag ends the fixed bytes; its length and value follow, per row
            tag = _varint((len(layout.names) + 1) << 3 | _LENGTH_DELIMITED)
            names, formats, offsets = [*names, "stamp"], [*formats, f"V{len(tag)}"], [*offsets, offset]
            offset += len(tag)
            self._headers.append(("stamp", np.void(tag)))
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})
        self._fields = [
            (field, layout.slices[field], field in layout.scalars)
            for field in layout.names
            if layout.sizes[field] > 0
        ]
        self._template = np.empty(0, self.dtype)

    @staticmethod
    def _FileDescriptorSet(name: str, layout: SignalLayout, timestamp: bool) -> bytes:
        file = descriptor_pb2.FileDescriptorProto(
            name=f"{PACKAGE}/{name}.proto", package=PACKAGE, syntax="proto3"
        )
        message = file.message_type.add(name=name)
        for number, field in enumerate(layout.names, start=1):
            message.field.add(
                name=field,
                number=number,
                type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL
                if field in layout.scalars
                else descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED,
            )
        if not timestamp:
            return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()
        file.dependency.append(_TIMESTAMP_FILE.name)
        message.field.add(
            name=TIMESTAMP,
            number=len(layout.names) + 1,
            type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE,
            type_name=_TIMESTAMP_TYPE,
            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
        )
        # Every file of the set, a dependency before the file that imports it (as protoc writes them).
        return descriptor_pb2.FileDescriptorSet(file=[_TIMESTAMP_FILE, file]).SerializeToString()

    def Encode(self, rows: np.ndarray, times_ns=None) -> list[bytes]:
        """One message's bytes per row of ``rows`` (rows, layout.size), each stamped with its log time.

        ``times_ns``: the rows' log times, ns (integers, 0 to 2**63 - 1; their
        bytes are computed once for every channel given the same times:
        :func:`StampBytes`); ``None`` writes no ``timestamp`` (a message
        without its time, as a codec with ``timestamp=False`` always writes).
        """
        count = len(rows)
        if len(self._template) < count:
            self._template = np.zeros(count, self.dtype)
            for header, value in self._headers:
                self._template[header] = value
        messages = self._template[:count]
        for field, part, scalar in self._fields:
            messages[field] = rows[:, part.start] if scalar else rows[:, part]
        data = messages.tobytes()
        size = self.dtype.itemsize
        if not self.timestamp or times_ns is None:
            bare = self._bare.itemsize
            return [data[i : i + bare] for i in range(0, count * size, size)]
        stamps = StampBytes(times_ns)
        if len(stamps) != count:
            raise ValueError(f"{count} rows and {len(stamps)} times")
        return [
            data[i : i + size] + stamp for i, stamp in zip(range(0, count * size, size), stamps, strict=True)
        ]

    @property
    def width(self) -> int:
        """The most bytes one of its messages has (with the longest time, when it has one)."""
        return self.dtype.itemsize + _STAMP_WIDTH if self.timestamp else self._bare.itemsize

    def Decode(self, messages: list[bytes], *, with_times: bool = False):
        """field -> (messages,) or (messages, size) values, if every message is this codec's layout
        (None otherwise: decode them with a protobuf reader).

        The ``timestamp`` is not among the fields: with ``with_times``, the
        answer is (the fields, the messages' times in ns, or None when they
        have none: a log written before the time was a field), or None.
        """
        count, width = len(messages), self.width
        lengths = np.fromiter(map(len, messages), np.int64, count)
        if (lengths > width).any():
            return None
        rows = np.frombuffer(b"".join([m.ljust(width, b"\0") for m in messages]), np.uint8)
        return self.DecodeRows(rows.reshape(count, width), lengths, with_times=with_times)

    def DecodeRows(self, rows: np.ndarray, lengths: np.ndarray, *, with_times: bool = False):
        """:meth:`Decode` of messages given as (messages, :attr:`width`) bytes, message i the first
        ``lengths[i]`` of row i (the bytes after it are not read): what a reader that has the
        messages in one buffer gives, without a Python pass per message."""
        count = len(lengths)
        size, bare = self.dtype.itemsize, self._bare.itemsize
        times = None
        if (lengths == bare).all():  # no time: the values alone (every old log; a time never written)
            array = np.ascontiguousarray(rows[:, :bare]).view(self._bare).reshape(count)
            headers = [(h, v) for h, v in self._headers if h != "stamp"]
        elif self.timestamp and ((lengths > size) & (lengths <= size + _STAMP_WIDTH)).all():
            array = np.ascontiguousarray(rows[:, :size]).view(self.dtype).reshape(count)
            headers = self._headers
            tails = np.array(rows[:, size : size + _STAMP_WIDTH])
            tails[np.arange(_STAMP_WIDTH) >= (lengths - size)[:, None]] = 0  # another message's bytes
            times = _ReadStamps(tails, lengths - size)
            if times is None:
                return None
        else:
            return None
        if any((array[header] != value).any() for header, value in headers):
            return None
        columns = {
            field: array[field].copy() if self.layout.sizes[field] else np.zeros((count, 0))
            for field in self.layout.names
        }
        return (columns, times) if with_times else columns

    @classmethod
    def Reading(cls, schema_name: str, schema: bytes, first: bytes) -> RowCodec | None:
        """The codec of a logged channel, from its schema and its first message (which sizes its vectors).

        None if the schema is not a flat message of doubles (read it with a protobuf reader).
        """
        package, _, name = schema_name.rpartition(".")
        try:
            files = descriptor_pb2.FileDescriptorSet.FromString(schema).file
        except Exception:  # not a FileDescriptorSet: not ours to read
            return None
        message = next(
            (m for f in files if f.package == package for m in f.message_type if m.name == name), None
        )
        if package != PACKAGE or message is None:
            return None
        values = list(message.field)
        last = values[-1] if values else None
        timestamp = (
            last is not None
            and last.name == TIMESTAMP
            and last.type == descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE
            and last.type_name == _TIMESTAMP_TYPE
        )
        if timestamp:
            values.pop()
        if any(f.type != descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE for f in values):
            return None
        lengths = _WireLengths(first)
        if lengths is None:
            return None
        fields = []
        for f in values:
            if f.label == descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED:
                fields.append((f.name, lengths.get(f.number, 0) // 8))
            else:
                fields.append((f.name, None))
        try:
            return cls(name, SignalLayout(fields), timestamp=timestamp)
        except ValueError:
            return None


def StampBytes(times_ns) -> list[bytes]:
    """Per log time (ns, 0 to 2**63 - 1), the bytes of its ``google.protobuf.Timestamp`` after the
    field's tag: its length, then seconds and nanos, each only when not 0 (as proto3 writes them).

    Alike for every channel: the last batch's are kept, so the channels of one
    batch, encoded one after the other with the same times, compute them once.
    """
    global _last_stamps
    t = np.ascontiguousarray(times_ns, dtype=np.int64)
    key = t.tobytes()
    last = _last_stamps
    if last[0] == key:
        return last[1]
    if t.ndim != 1 or (t < 0).any():
        raise ValueError("log times are a sequence of nanoseconds from 0")
    count = len(t)
    parts = np.empty((2, count), np.int64)  # seconds, nanos
    np.divmod(t, _NS, out=(parts[0], parts[1]))
    # Each row: [length, 0x08, seconds' 5 varint bytes, 0x10, nanos' 5 varint bytes], then the bytes used.
    more = parts[:, :, None] >= _VARINT_NEXT  # a byte follows byte k
    table = np.empty((count, _STAMP_WIDTH), np.uint8)
    varints = (parts[:, :, None] >> _VARINT_SHIFTS) & 0x7F | more << 7
    table[:, 2:7], table[:, 8:13] = varints
    table[:, 1], table[:, 7] = 0x08, 0x10
    used = np.where(parts > 0, more.sum(axis=2) + 2, 0)  # key and varint, or nothing for a 0
    table[:, 0] = used[0] + used[1]
    keep = np.empty((count, _STAMP_WIDTH), bool)
    keep[:, 0] = True
    keep[:, 1:7] = np.arange(6) < used[0][:, None]
    keep[:, 7:13] = np.arange(6) < used[1][:, None]
    data = table[keep].tobytes()
    ends = np.cumsum(table[:, 0] + 1, dtype=np.int64).tolist()
    stamps = [data[a:b] for a, b in zip([0, *ends][: len(ends)], ends, strict=True)]
    _last_stamps = (key, stamps)
    return stamps


_last_stamps: tuple[bytes | None, list[bytes]] = (None, [])  # the last batch's (times' bytes, stamps)
_VARINT_SHIFTS = 7 * np.arange(5)  # values under 2**35: seconds to 2**63 ns, nanos under 10**9
_VARINT_NEXT = 1 << (7 * np.arange(1, 6))


def _ReadStamps(tails: np.ndarray, lengths: np.ndarray) -> np.ndarray | None:
    """The times (ns) of (messages, _STAMP_WIDTH) Timestamp bytes after their tags (0 past each one's
    ``lengths``), as :func:`StampBytes` writes them; None if one is not that."""
    rows = np.arange(len(tails))
    if (tails[:, 0] != lengths - 1).any():
        return None
    at = np.ones(len(tails), np.int64)
    values = {}
    for key in (0x08, 0x10):
        present = (at < lengths) & (tails[rows, np.minimum(at, _STAMP_WIDTH - 1)] == key)
        value, going = np.zeros(len(tails), np.int64), present.copy()
        at = at + present
        for k in range(5):
            byte = tails[rows, np.minimum(at, _STAMP_WIDTH - 1)].astype(np.int64)
            value |= np.where(going, (byte & 0x7F) << (7 * k), 0)
            at = at + going
            going &= (byte & 0x80) != 0
        if going.any():
            return None
        values[key] = value
    if (at != lengths).any() or (values[0x10] >= _NS).any():
        return None
    return values[0x08] * _NS + values[0x10]


def _WireLengths(message: bytes) -> dict[int, int] | None:
    """field number -> the bytes of its value in one protobuf message; None if it is not all
    doubles and packed doubles."""
    lengths, at = {}, 0
    try:
        while at < len(message):
            key, at = _ReadVarint(message, at)
            number, wire = key >> 3, key & 7
            if wire == _FIXED64:
                size = 8
            elif wire == _LENGTH_DELIMITED:
                size, at = _ReadVarint(message, at)
            else:
                return None
            lengths[number] = size
            at += size
    except IndexError:
        return None
    return lengths if at == len(message) else None


def _ReadVarint(data: bytes, at: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, at
        shift += 7
