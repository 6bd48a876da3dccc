"""An MCAP file's messages read channel by channel in bulk (:func:`ReadChunkedMessages`).

What :func:`~sm_drake.log.mcap_reader.ReadSignalLog` reads a whole log with.
The mcap library's reader makes a Python object of every record (a log of
the case study holds 176 000 messages), which cost seconds; here each chunk
is decompressed whole and its CRC checked (as the library's reader does with
``validate_crcs``), its records walked once to find where each message is,
and a channel's messages come out as numpy arrays: their log times and
their bytes row by row, which :meth:`~sm_drake.log.protobuf_rows.RowCodec.DecodeRows`
reads in one pass. The messages are those the library's ``iter_messages``
yields, in its order (the chunks in the summary's order, the records in
each chunk's).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import IO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError, UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Schema
from mcap.stream_reader import CRCValidationError
from mcap.summary import Summary

_RECORD = struct.Struct("<BQH")  # a record's opcode and length, then (for a message) its channel id
_RECORD_HEAD = struct.Struct("<BQ")  # a record's opcode and length alone (a record too short for more)
_HEAD = 9  # a record's opcode and length
_MESSAGE_HEAD = 22  # a message's channel id, sequence, log time and publish time, before its data
_LOG_TIME = 6  # the log time's place in a message record after the head
_PAD = 1 << 16  # zeros after the last chunk: a row of the last message reads no further than the buffer


@dataclass
class ChannelMessages:
    """One channel's messages in the file's order: their log times and where their bytes are."""

    channel: Channel
    schema: Schema | None
    times: np.ndarray  # (messages,) log times, ns (int64)
    starts: np.ndarray  # (messages,) where each message's data begins in ``buffer``
    lengths: np.ndarray  # (messages,) its length in bytes
    buffer: np.ndarray  # uint8: the chunks read, decompressed, end to end, then zeros

    def First(self) -> bytes:
        """The first message's bytes."""
        start, length = int(self.starts[0]), int(self.lengths[0])
        return self.buffer[start : start + length].tobytes()

    def Messages(self) -> list[bytes]:
        """Each message's bytes."""
        data = self.buffer.data
        return [
            bytes(data[a : a + n]) for a, n in zip(self.starts.tolist(), self.lengths.tolist(), strict=True)
        ]

    def Rows(self, width: int) -> np.ndarray:
        """(messages, width) bytes: each message's first ``width`` bytes, then (if it is shorter)
        whatever follows it in the file, not its own: read each row no further than its length."""
        buffer = self.buffer
        if len(self.starts) and int(self.starts.max()) + width > len(buffer):
            buffer = np.concatenate([buffer, np.zeros(width, np.uint8)])
        return np.lib.stride_tricks.sliding_window_view(buffer, width)[self.starts]


def ReadChunkedMessages(
    stream: IO[bytes], summary: Summary, topics: list[str] | None = None
) -> dict[str, ChannelMessages]:
    """Every message of ``topics`` (or all) in the chunks the summary indexes, by topic, CRCs checked.

    Only the chunks the summary indexes are read (as the library's seeking
    reader does): use it on a file whose summary has chunk indexes.

    Raises:
        McapError: a chunk's CRC does not match (``CRCValidationError``), its compression is
            unknown, a record runs past its chunk, or a message is of a channel the summary lacks.
    """
    wanted = {
        channel_id
        for channel_id, channel in summary.channels.items()
        if topics is None or channel.topic in topics
    }
    chunks, at = [], 0
    starts: dict[int, list[int]] = {}
    lengths: dict[int, list[int]] = {}
    for index in summary.chunk_indexes:
        # A chunk that says which channels it holds, none of them wanted, is not read (the library's
        # choice too); one that does not say is.
        if index.message_index_offsets and wanted.isdisjoint(index.message_index_offsets):
            continue
        stream.seek(index.chunk_start_offset + _HEAD)
        data = _Decompressed(Chunk.read(ReadDataStream(stream)))
        _Walk(data, at, starts, lengths)
        chunks.append(data)
        at += len(data)
    unknown = set(starts) - set(summary.channels)
    if unknown:
        raise McapError(f"a message of channel {min(unknown)}, which the summary does not have")
    buffer = np.frombuffer(b"".join([*chunks, bytes(_PAD)]), np.uint8)
    out = {}
    for channel_id in sorted(wanted & set(starts)):
        channel = summary.channels[channel_id]
        record = np.array(starts[channel_id], np.int64)
        times = np.lib.stride_tricks.sliding_window_view(buffer, 8)[record + _HEAD + _LOG_TIME]
        out[channel.topic] = ChannelMessages(
            channel=channel,
            schema=summary.schemas.get(channel.schema_id),
            times=np.ascontiguousarray(times).view("<u8").ravel().astype(np.int64),
            starts=record + _HEAD + _MESSAGE_HEAD,
            lengths=np.array(lengths[channel_id], np.int64) - _MESSAGE_HEAD,
            buffer=buffer,
        )
    return out


def _Decompressed(chunk: Chunk) -> bytes:
    """A chunk's records, its CRC checked (when it has one: 0 is none), as the library does."""
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise UnsupportedCompressionError(chunk.compression)
    if chunk.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise CRCValidationError(expected=chunk.uncompressed_crc, actual=crc, record=chunk)
    return data


def _Walk(data: bytes, offset: int, starts: dict[int, list[int]], lengths: dict[int, list[int]]) -> None:
    """Appends where each message record of ``data`` begins (+ ``offset``) and its length, by channel."""
    at, end, read, message = 0, len(data), _RECORD.unpack_from, Opcode.MESSAGE
    while at < end:
        if end - at >= _RECORD.size:
            opcode, length, channel_id = read(data, at)
        elif end - at >= _HEAD:
            (opcode, length), channel_id = _RECORD_HEAD.unpack_from(data, at), None
        else:
            raise McapError("a chunk ends inside a record")
        if at + _HEAD + length > end:
            raise McapError("a record runs past the end of its chunk")
        if opcode == message:
            if length < _MESSAGE_HEAD:
                raise McapError("a message record shorter than its fields")
            if channel_id not in starts:
                starts[channel_id], lengths[channel_id] = [], []
            starts[channel_id].append(offset + at)
            lengths[channel_id].append(length)
        at += _HEAD + length
