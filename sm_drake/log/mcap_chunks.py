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
_INDEX_HEAD = struct.Struct("<BQHI")  # a message index's opcode, length, channel id and entries' bytes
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
    # A chunk that says which channels it holds, none of them wanted, is not read (the library's
    # choice too); one that does not say is.
    indexes = [
        index
        for index in summary.chunk_indexes
        if not (index.message_index_offsets and wanted.isdisjoint(index.message_index_offsets))
    ]
    chunks = []
    for index in indexes:
        stream.seek(index.chunk_start_offset + _HEAD)
        chunks.append(_Decompressed(Chunk.read(ReadDataStream(stream))))
    bases = np.cumsum([0, *map(len, chunks)])  # where each chunk's records begin in the buffer
    buffer = np.frombuffer(b"".join([*chunks, bytes(_PAD)]), np.uint8)
    located = _Indexed(stream, summary, indexes, bases, buffer, wanted)
    if located is None:  # no message indexes, or not ones to trust: every record walked
        located = _Walked(chunks, bases)
        unknown = set(located) - set(summary.channels)
        if unknown:
            raise McapError(f"a message of channel {min(unknown)}, which the summary does not have")
    out = {}
    for channel_id in sorted(wanted & set(located)):
        channel = summary.channels[channel_id]
        record, length = located[channel_id]
        out[channel.topic] = ChannelMessages(
            channel=channel,
            schema=summary.schemas.get(channel.schema_id),
            times=_Uint64(buffer, record + _HEAD + _LOG_TIME),
            starts=record + _HEAD + _MESSAGE_HEAD,
            lengths=length - _MESSAGE_HEAD,
            buffer=buffer,
        )
    return out


def _Uint64(buffer: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The little-endian 64-bit integers at ``at`` in ``buffer``, as int64."""
    eight = np.lib.stride_tricks.sliding_window_view(buffer, 8)[at]
    return np.ascontiguousarray(eight).view("<u8").ravel().astype(np.int64)


def _Indexed(stream, summary, indexes, bases, buffer, wanted) -> dict[int, tuple] | None:
    """channel id -> (where each message record begins in ``buffer``, its length), from the message
    indexes after each chunk, in the file's order; None unless every chunk has them and they hold up:
    each entry a message record of its channel within its chunk, none twice, as many per channel as
    the summary's statistics count (so none is missed)."""
    counts = summary.statistics.channel_message_counts if summary.statistics is not None else None
    if counts is None or not all(index.message_index_offsets for index in indexes):
        return None
    found: dict[int, list[np.ndarray]] = {}
    ends: dict[int, list[np.ndarray]] = {}
    for index, base, end in zip(indexes, bases[:-1].tolist(), bases[1:].tolist(), strict=True):
        start = index.chunk_start_offset + index.chunk_length  # the chunk's message indexes follow it
        stream.seek(start)
        block = stream.read(index.message_index_length)
        for channel_id, offset in index.message_index_offsets.items():
            if channel_id not in wanted:
                continue
            at = offset - start
            opcode, _, indexed, size = _INDEX_HEAD.unpack_from(block, at)
            if opcode != Opcode.MESSAGE_INDEX or indexed != channel_id or size % 16:
                return None
            entries = np.frombuffer(block, "<u8", size // 8, at + _INDEX_HEAD.size).reshape(-1, 2)
            found.setdefault(channel_id, []).append(entries[:, 1].astype(np.int64) + base)
            ends.setdefault(channel_id, []).append(np.full(len(entries), end, np.int64))
    located = {}
    for channel_id in wanted:
        if channel_id not in found:
            if counts.get(channel_id, 0):
                return None
            continue
        record, end = np.concatenate(found[channel_id]), np.concatenate(ends[channel_id])
        order = np.argsort(record, kind="stable")
        record, end = record[order], end[order]
        if (
            len(record) != counts.get(channel_id)
            or (np.diff(record) <= 0).any()
            or (record + _HEAD + _MESSAGE_HEAD > end).any()
        ):
            return None
        length = _Uint64(buffer, record + 1)
        channel = buffer[record + _HEAD].astype(np.int64) | buffer[record + _HEAD + 1].astype(np.int64) << 8
        if (buffer[record] != Opcode.MESSAGE).any() or (channel != channel_id).any():
            return None
        if (length < _MESSAGE_HEAD).any() or (record + _HEAD + length > end).any():
            return None
        located[channel_id] = (record, length)
    return located


def _Walked(chunks: list[bytes], bases: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """channel id -> (where each message record begins, its length): every record of every chunk
    walked, in the file's order."""
    starts: dict[int, list[int]] = {}
    lengths: dict[int, list[int]] = {}
    for data, base in zip(chunks, bases.tolist(), strict=False):
        _Walk(data, base, starts, lengths)
    return {
        channel_id: (np.array(starts[channel_id], np.int64), np.array(lengths[channel_id], np.int64))
        for channel_id in starts
    }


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
