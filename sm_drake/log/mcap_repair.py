"""Repairing a damaged MCAP log (``sm-drake repair``): every whole record copied into a valid file.

A run killed with SIGKILL, or a machine that lost power, leaves its log without
a footer and with a torn last chunk; :func:`RepairMcapLog` reads it as far as it
is whole.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from sm_drake.errors import SmDrakeError
from sm_drake.files import CheckOutputs, LogExistsError, NewPartial


class RepairError(SmDrakeError, RuntimeError):
    """A log could not be read at all (not an MCAP file)."""


@dataclass
class RepairReport:
    messages: int  # messages recovered
    last_log_time: int | None  # ns, the last message recovered
    complete: bool  # the input had its footer: nothing was lost


def RepairMcapLog(damaged: str | Path, repaired: str | Path) -> RepairReport:
    """Copies every whole record of ``damaged`` into a new, valid MCAP file ``repaired``.

    A writer killed mid-run (SIGKILL, power loss) leaves no footer and a torn
    last chunk: the records up to the break are read in order (schemas,
    channels, messages, metadata) and written again with a proper summary.
    ``repaired`` must not exist.

    Raises:
        LogExistsError: ``repaired`` exists.
        RepairError: ``damaged`` is not an MCAP file, or holds no whole message.
    """
    damaged, repaired = Path(damaged), Path(repaired)
    if repaired.exists() or repaired.is_symlink():
        raise LogExistsError(f"{repaired} exists; repair never overwrites: choose another --out")
    CheckOutputs(repaired, inputs=[damaged])
    if not damaged.is_file():
        raise RepairError(f"no log {damaged}")
    with open(damaged, "rb") as f:
        head = f.read(8)
    if head != b"\x89MCAP0\r\n":
        raise RepairError(f"{damaged} is not an MCAP file (bad magic)")
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    count, last, complete = 0, None, False
    partial = NewPartial(repaired)  # a file of its own: never the input, nor any file of the user's
    try:
        with open(damaged, "rb") as source, open(partial, "wb") as target:
            writer = Writer(target)
            writer.start(profile="", library="sm-drake repair")
            records = iter(StreamReader(source, validate_crcs=True).records)
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except Exception:  # the break: a torn record, a bad CRC, the end of the bytes
                    break
                # A complete log repeats its schemas and channels in its summary: written once.
                if isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schemas.get(record.schema_id, 0),
                        record.metadata,
                    )
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(
                        channels[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    count += 1
                    last = record.log_time if last is None else max(last, record.log_time)
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)
                elif isinstance(record, Footer):
                    complete = True
            writer.finish()
    except BaseException:  # a write that failed (a full disk, Ctrl-C): no half-written copy is left
        partial.unlink(missing_ok=True)
        raise
    if count == 0:
        partial.unlink(missing_ok=True)
        raise RepairError(f"{damaged}: no whole message to recover (its bytes break before the first one)")
    partial.replace(repaired)
    return RepairReport(messages=count, last_log_time=last, complete=complete)
