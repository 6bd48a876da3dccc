"""The log's encoding, measured: what writing one tick's signals costs, and the file it makes.

Takes every block's rows (and the robot's state) from 2 s of the paper's
scenario and writes them to MCAP through foxglove-sdk three ways, batches of
200 ticks as the run's logger does:

- ``json``: one JSON channel per block, a dict and orjson per message (an
  encoding the readers read too);
- ``protobuf per channel``: one protobuf channel per block, the batch encoded
  by ``RowCodec`` (the log now);
- ``protobuf per tick``: one protobuf message per tick holding every channel's
  values (fewer messages, but one topic: Foxglove's plots and the figures would
  read fields of one message instead of a channel per block).

Prints the CPU time per tick (median of --rounds, the three alternating) and
the file's size; then what ``RowCodec.Encode`` alone costs per batch of every
channel, with each message's ``timestamp`` (the log) and without it (the log
before the field).

    .venv/bin/python tools/bench_log_encoding.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import foxglove
import numpy as np
import orjson

from sm_drake.blocks.signals import SignalLayout
from sm_drake.load import LoadScenario
from sm_drake.log.mcap_log import BATCH_TICKS, WRITE_OPTIONS, robot_layout
from sm_drake.log.protobuf_rows import RowCodec
from sm_drake.run.simulate import simulate


def Rows():
    """(log times ns, channel -> layout, channel -> (ticks, size) rows) of a 2 s run."""
    run = simulate(LoadScenario(overrides=["simulation.duration_max=2.0"]))
    layouts = {name: block.signal_layout for name, block in run.handles.blocks().items()}
    layouts["robot"] = robot_layout(run.q.shape[1], run.qdot.shape[1])
    rows = {}
    for name, layout in layouts.items():
        if name == "robot":
            rows[name] = np.hstack([run.q, run.qdot])
            continue
        signals = run.signals[name]
        rows[name] = np.hstack([np.asarray(signals[f], float).reshape(len(run.t), -1) for f in layout.names])
    return np.round(run.t * 1e9).astype(np.int64), layouts, rows


def WriteJson(context, times, layouts, rows):
    channels = {
        name: foxglove.Channel(f"/{name}", schema={"type": "object"}, context=context) for name in layouts
    }
    fields = {
        name: [(f, layout.slices[f], f in layout.scalars) for f in layout.names]
        for name, layout in layouts.items()
    }
    for start in range(0, len(times), BATCH_TICKS):
        batch_times = times[start : start + BATCH_TICKS].tolist()
        for name, channel in channels.items():
            for values, log_time in zip(
                rows[name][start : start + BATCH_TICKS].tolist(), batch_times, strict=True
            ):
                message = {f: (values[p.start] if scalar else values[p]) for f, p, scalar in fields[name]}
                channel.log(orjson.dumps(message), log_time=log_time)


def _ProtobufChannel(context, topic, codec):
    schema = foxglove.Schema(name=codec.name, encoding="protobuf", data=codec.schema)
    return foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=context)


def WritePerChannel(context, times, layouts, rows):
    codecs = {name: RowCodec(name, layout) for name, layout in layouts.items()}
    channels = {name: _ProtobufChannel(context, f"/{name}", codec) for name, codec in codecs.items()}
    for start in range(0, len(times), BATCH_TICKS):
        stamps = times[start : start + BATCH_TICKS]
        batch_times = stamps.tolist()
        for name, channel in channels.items():
            messages = codecs[name].Encode(rows[name][start : start + BATCH_TICKS], stamps)
            for message, log_time in zip(messages, batch_times, strict=True):
                channel.log(message, log_time=log_time)


def WritePerTick(context, times, layouts, rows):
    fields = [
        (f"{name}_{f}", layout.sizes[f] if f not in layout.scalars else None)
        for name, layout in layouts.items()
        for f in layout.names
    ]
    codec = RowCodec("tick", SignalLayout(fields))
    channel = _ProtobufChannel(context, "/tick", codec)
    table = np.hstack([rows[name] for name in layouts])
    for start in range(0, len(times), BATCH_TICKS):
        stamps = times[start : start + BATCH_TICKS]
        for message, log_time in zip(
            codec.Encode(table[start : start + BATCH_TICKS], stamps), stamps.tolist(), strict=True
        ):
            channel.log(message, log_time=log_time)


WAYS = {"json": WriteJson, "protobuf per channel": WritePerChannel, "protobuf per tick": WritePerTick}


def Once(write, folder: Path, times, layouts, rows) -> tuple[float, int]:
    path = folder / "encoding.mcap"
    context = foxglove.Context()
    writer = foxglove.open_mcap(
        path,
        allow_overwrite=True,
        context=context,
        writer_options=foxglove.mcap.MCAPWriteOptions(**WRITE_OPTIONS),
    )
    start = time.process_time()
    write(context, times, layouts, rows)
    writer.close()
    return (time.process_time() - start) / len(times) * 1e6, path.stat().st_size


def EncodeOnly(times, layouts, rows, *, stamped: bool) -> float:
    """RowCodec.Encode of every channel, wall time per batch of BATCH_TICKS ticks, µs (median)."""
    codecs = {name: RowCodec(name, layout) for name, layout in layouts.items()}
    batches = []
    for start in range(0, len(times) - BATCH_TICKS + 1, BATCH_TICKS):
        stamps = times[start : start + BATCH_TICKS] if stamped else None
        begin = time.perf_counter()
        for name, codec in codecs.items():
            codec.Encode(rows[name][start : start + BATCH_TICKS], stamps)
        batches.append(time.perf_counter() - begin)
    return statistics.median(batches) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    times, layouts, rows = Rows()
    cost = {name: [] for name in WAYS}
    size = {}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.rounds):
            for name, write in WAYS.items():
                us, size[name] = Once(write, Path(folder), times, layouts, rows)
                cost[name].append(us)
    seconds = len(times) * 0.0005
    print(f"{len(times)} ticks, {len(layouts)} channels")
    for name in WAYS:
        print(
            f"{name:21s} {statistics.median(cost[name]):6.1f} us CPU per tick, "
            f"{size[name] / 1e6 / seconds:.2f} MB per simulated second"
        )
    for stamped in (True, False):
        us = statistics.median(EncodeOnly(times, layouts, rows, stamped=stamped) for _ in range(args.rounds))
        what = "with timestamp" if stamped else "without timestamp"
        print(f"RowCodec.Encode {what:17s} {us:6.0f} us per batch of {BATCH_TICKS} ticks, every channel")


if __name__ == "__main__":
    main()
