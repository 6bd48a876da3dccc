"""A signal layout's rows as protobuf messages: the schema, a batch encoder, a decoder.

One channel's message is a flat proto3 message of the layout's signals in
order, field numbers from 1: a scalar signal is ``double``, a vector one
``repeated double`` (packed, written only if it holds a value), booleans
0/1 as every value. Foxglove and any protobuf reader decode it from the
FileDescriptorSet the channel's schema carries; non-finite values are kept
as they are (an infinite bound stays infinite).

The messages of one layout all have the same bytes but for the values, so
:class:`RowCodec` writes a whole batch of rows with one numpy structured
array (the tags and lengths filled once, the values copied column by column)
instead of a Python pass per message, and reads them back the same way.
Values are copied, never converted: the doubles of the log are the doubles
of the run, bit for bit.
"""

from __future__ import annotations

import re

import numpy as np
from google.protobuf import descriptor_pb2

from sm_drake.blocks.signals import SignalLayout

PACKAGE = "sm_drake"
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_FIXED64, _LENGTH_DELIMITED = 1, 2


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

    Raises:
        ValueError: a name is not a protobuf identifier.
    """

    def __init__(self, name: str, layout: SignalLayout):
        CheckName(name, "channel name")
        for field in layout.names:
            CheckName(field, f"field name of channel {name!r}:")
        self.name = f"{PACKAGE}.{name}"
        self.layout = layout
        self.schema = self._FileDescriptorSet(name, layout)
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
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})
        self._fields = [
            (field, layout.slices[field], field in layout.scalars)
            for field in layout.names
            if layout.sizes[field] > 0
        ]
        self._template = np.empty(0, self.dtype)

    @staticmethod
    def _FileDescriptorSet(name: str, layout: SignalLayout) -> bytes:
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
        return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()

    def Encode(self, rows: np.ndarray) -> list[bytes]:
        """One message's bytes per row of ``rows`` (rows, layout.size)."""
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
        return [data[i : i + size] for i in range(0, count * size, size)]

    def Decode(self, messages: list[bytes]) -> dict[str, np.ndarray] | None:
        """field -> (messages,) or (messages, size) values, if every message is this codec's layout
        (None otherwise: decode them with a protobuf reader)."""
        size = self.dtype.itemsize
        if any(len(m) != size for m in messages):
            return None
        array = np.frombuffer(b"".join(messages), self.dtype)
        if any((array[header] != value).any() for header, value in self._headers):
            return None
        return {
            field: array[field].copy() if self.layout.sizes[field] else np.zeros((len(messages), 0))
            for field in self.layout.names
        }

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
        if any(f.type != descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE for f in message.field):
            return None
        lengths = _WireLengths(first)
        if lengths is None:
            return None
        fields = []
        for f in message.field:
            if f.label == descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED:
                fields.append((f.name, lengths.get(f.number, 0) // 8))
            else:
                fields.append((f.name, None))
        try:
            return cls(name, SignalLayout(fields))
        except ValueError:
            return None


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
