"""A log's chunks read in bulk: the messages the mcap library's reader yields, in its order, the
chunks' CRCs checked."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from mcap.writer import CompressionType, IndexType, Writer

from sm_drake.log.mcap_chunks import ReadChunkedMessages
from sm_drake.log.mcap_reader import LogReadError, ReadSignalLog
from sm_drake.log.protobuf_rows import RowCodec


def _write(path, compression=CompressionType.ZSTD, chunk_size=2000, index_types=IndexType.ALL):
    """Three channels over many small chunks: rows of a protobuf layout (one of them logged out of
    time order), text messages of every length from 0, and JSON."""
    from sm_drake.blocks.signals import SignalLayout

    codec = RowCodec("rows", SignalLayout([("a", None), ("v", 3)]))
    rows = np.arange(400, dtype=float).reshape(100, 4)
    times = np.arange(100) * 500_000
    times[[40, 41]] = times[[41, 40]]
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=compression, index_types=index_types)
        writer.start()
        writer.add_metadata("run", {"k": "v"})
        proto = writer.register_schema(codec.name, "protobuf", codec.schema)
        channels = {
            "/rows": writer.register_channel("/rows", "protobuf", proto),
            "/text": writer.register_channel("/text", "text", 0),
            "/json": writer.register_channel(
                "/json", "json", writer.register_schema("j", "jsonschema", b"{}")
            ),
        }
        for k, (message, t) in enumerate(zip(codec.Encode(rows, times), times, strict=True)):
            writer.add_message(channels["/rows"], int(t), message, int(t))
            writer.add_message(channels["/text"], int(t), b"PAYLOAD-%03d" % k + b"x" * k, int(t))
            if k % 7 == 0:
                writer.add_message(channels["/json"], int(t), b'{"k": %d}' % k, int(t))
        writer.finish()
    return rows, times


def _library(path, topics=None):
    """topic -> (log times, messages) as the mcap library's reader yields them, in the file's order."""
    out: dict[str, tuple[list, list]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f, validate_crcs=True).iter_messages(
            topics=topics, log_time_order=False
        ):
            times, data = out.setdefault(channel.topic, ([], []))
            times.append(message.log_time)
            data.append(message.data)
    return out


@pytest.mark.parametrize("compression", list(CompressionType), ids=lambda c: c.name.lower())
def test_the_messages_are_the_library_s_in_its_order(tmp_path, compression):
    path = tmp_path / "log.mcap"
    _write(path, compression)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert len(summary.chunk_indexes) > 5
        read = ReadChunkedMessages(f, summary)
    library = _library(path)
    assert read.keys() == library.keys() == {"/rows", "/text", "/json"}
    for topic, (times, data) in library.items():
        np.testing.assert_array_equal(read[topic].times, times)
        assert read[topic].Messages() == data
        assert read[topic].First() == data[0]
        rows = read[topic].Rows(16)
        for row, length, message in zip(rows, read[topic].lengths, data, strict=True):
            assert row[: min(length, 16)].tobytes() == message[:16]


def _same_as_the_library(path):
    with open(path, "rb") as f:
        read = ReadChunkedMessages(f, make_reader(f).get_summary())
    library = _library(path)
    assert read.keys() == library.keys()
    for topic, (times, data) in library.items():
        np.testing.assert_array_equal(read[topic].times, times)
        assert read[topic].Messages() == data


def test_without_message_indexes_every_record_is_walked(tmp_path):
    path = tmp_path / "log.mcap"
    _write(path, index_types=IndexType.CHUNK)
    with open(path, "rb") as f:
        assert not any(index.message_index_offsets for index in make_reader(f).get_summary().chunk_indexes)
    _same_as_the_library(path)


def test_a_message_index_that_does_not_hold_up_is_not_followed(tmp_path):
    """An entry of a message index that points one byte off (not at a message of its channel) or
    one dropped (fewer than the statistics count): the records are walked instead."""
    path = tmp_path / "log.mcap"
    _write(path, CompressionType.NONE)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    text = next(i for i, c in summary.channels.items() if c.topic == "/text")
    at = summary.chunk_indexes[3].message_index_offsets[text]
    original = path.read_bytes()
    data = bytearray(original)
    entry = at + 15 + 8  # the first entry's offset, after the record's head and the entry's time
    data[entry : entry + 8] = (int.from_bytes(data[entry : entry + 8], "little") + 1).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    _same_as_the_library(path)
    data = bytearray(original)
    data[at + 11 : at + 15] = (int.from_bytes(data[at + 11 : at + 15], "little") - 16).to_bytes(4, "little")
    path.write_bytes(bytes(data))  # the index's last entry left out (its bytes now after the record)
    _same_as_the_library(path)


def test_only_the_topics_asked_for(tmp_path):
    path = tmp_path / "log.mcap"
    _write(path)
    with open(path, "rb") as f:
        read = ReadChunkedMessages(f, make_reader(f).get_summary(), ["/json", "/none"])
    assert list(read) == ["/json"]
    assert read["/json"].Messages() == _library(path, ["/json"])["/json"][1]


def test_the_signals_read_in_log_time_order_as_written(tmp_path):
    path = tmp_path / "log.mcap"
    rows, times = _write(path)
    log = ReadSignalLog(path)
    order = np.argsort(times, kind="stable")
    np.testing.assert_array_equal(log.times["/rows"], times[order])
    np.testing.assert_array_equal(log.channels["/rows"]["a"], rows[order, 0])
    np.testing.assert_array_equal(log.channels["/rows"]["v"], rows[order, 1:])
    assert log.messages["/json"] == [{"k": k} for k in range(0, 100, 7)]
    assert log.metadata == {"run": {"k": "v"}}


def test_a_chunk_whose_bytes_changed_fails_its_crc(tmp_path):
    path = tmp_path / "log.mcap"
    _write(path, CompressionType.NONE)
    data = bytearray(path.read_bytes())
    at = data.index(b"PAYLOAD-042")
    data[at + 8] ^= 1  # within a message's data: the records parse, the CRC does not hold
    path.write_bytes(bytes(data))
    with open(path, "rb") as f, pytest.raises(CRCValidationError):
        ReadChunkedMessages(f, make_reader(f).get_summary())
    with pytest.raises(LogReadError, match="CRCValidationError"):
        ReadSignalLog(path)
