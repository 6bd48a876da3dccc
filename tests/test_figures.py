"""The figures command draws every figure from a short run's log, and only from the log."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest
from cases import LITERAL
from conftest import cli

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate
from sm_drake.studies.figure_log import ReadLog
from sm_drake.studies.figures import FIGURES, Claims, DrawFigures


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("figures") / "short.mcap"
    simulate(LoadScenario(overrides=["simulation.duration_max=1.5"]), log_path=path)
    return path


@pytest.mark.slow
def test_figures_command_draws_figures_5_to_12(short_log, tmp_path):
    out = tmp_path / "figs"
    result = cli("figures", str(short_log), "--out", str(out))
    assert result.returncode == 0, result.stderr
    pngs = sorted(out.glob("fig*.png"))
    assert [p.name[:5] for p in pngs] == [f"fig{n:02d}" for n in range(5, 13)]
    for png in pngs:
        image = matplotlib.image.imread(png)
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert image[..., :3].std() > 0.05, f"{png.name} looks blank"
    index = (out / "index.html").read_text()
    for png in pngs:
        assert f'src="{png.name}"' in index
    assert len(FIGURES) == 8


@pytest.mark.slow
def test_two_processes_draw_the_same_files_as_one(short_log, tmp_path):
    one = DrawFigures(short_log, tmp_path / "one", fork=False)
    two = DrawFigures(short_log, tmp_path / "two", fork=True)
    assert [p.name for p in one] == [p.name for p in two] and len(one) == 9
    for a, b in zip(one, two, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_the_log_alone_carries_what_the_figures_need(short_log):
    log = ReadLog(short_log)
    assert log.scenario.name == "puma560_spray_painting"
    assert log.constraints["path_conditioning"] == ["a", "b", "c", "d"]
    assert log.channels["/redundancy_resolution"]["points"].shape == (3001, 18)
    # The robot at t = 0 from /tf: the tracked point is p(0).
    np.testing.assert_allclose(
        log.robot_points_t0["tcp"], log.channels["/kinematic_controller"]["p"][0], atol=1e-9
    )


@pytest.mark.slow
def test_figures_of_a_missing_or_foreign_file(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_text("not a log")
    for path in (tmp_path / "missing.mcap", junk):
        result = cli("figures", str(path))
        assert result.returncode == 2
        assert result.stderr.startswith("sm-drake: error: ") and result.stderr.count("\n") == 1


def test_foxglove_layout_plots_only_what_the_log_has(short_log):
    """Every plot path of tools/foxglove_layout.json names a channel and field of a real log."""
    from layouts import CheckLayout

    from sm_drake.log.mcap_reader import ReadSignalLog

    assert CheckLayout("foxglove_layout.json", ReadSignalLog(short_log)) >= 20


@pytest.mark.slow
def test_captions_say_whether_the_run_shows_the_paper_s_claim(short_log, tmp_path):
    """Fig. 12's caption states the paper's claim and whether the log shows it."""
    claims = {label: departure for label, _, departure in Claims(ReadLog(short_log))}
    assert claims["Fig. 12"] is None  # the default: joint speeds within their limits after 1 s
    literal = tmp_path / "literal.mcap"
    overrides = ["simulation.duration_max=1.5", *LITERAL]
    simulate(LoadScenario(overrides=overrides), log_path=literal)
    departure = dict((label, d) for label, _, d in Claims(ReadLog(literal)))["Fig. 12"]
    assert departure is not None and "joint 4 reaches" in departure and "(limit 1)" in departure
    page = DrawFigures(literal, tmp_path / "figures")[-1].read_text()
    assert "Departs from the paper" in page and "joint 4 reaches" in page


@pytest.mark.slow
def test_a_log_of_json_channels_from_before_protobuf_reads_to_the_same_arrays(short_log, tmp_path):
    """A log whose signals are JSON channels (the same topics and fields, null for a non-finite number)
    reads to the same arrays as the protobuf one it is rebuilt from here."""
    import orjson
    from mcap.reader import make_reader
    from mcap.writer import Writer

    old = tmp_path / "json.mcap"
    with open(short_log, "rb") as source, open(old, "wb") as target:
        reader = make_reader(source)
        signals = ReadLog(short_log).channels
        writer = Writer(target)
        writer.start()
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        ids, index = {}, {topic: 0 for topic in signals}
        for schema, channel, message in reader.iter_messages():
            if channel.topic not in ids:
                if channel.topic in signals:
                    json_schema = writer.register_schema(f"sm_drake.{channel.topic[1:]}", "jsonschema", b"{}")
                    ids[channel.topic] = writer.register_channel(channel.topic, "json", json_schema)
                else:  # /tf and /scene: protobuf in either kind of log
                    kept = writer.register_schema(schema.name, schema.encoding, schema.data)
                    ids[channel.topic] = writer.register_channel(
                        channel.topic, channel.message_encoding, kept
                    )
            data = message.data
            if channel.topic in signals:
                row = index[channel.topic]
                index[channel.topic] += 1
                fields = {
                    name: [None if not np.isfinite(x) else float(x) for x in np.atleast_1d(values[row])]
                    if values.ndim > 1
                    else (None if not np.isfinite(values[row]) else float(values[row]))
                    for name, values in signals[channel.topic].items()
                }
                data = orjson.dumps(fields)
            writer.add_message(ids[channel.topic], message.log_time, data, message.publish_time)
        writer.finish()
    read = ReadLog(old).channels
    assert read.keys() == signals.keys()
    for topic, fields in signals.items():
        for name, values in fields.items():
            finite = np.isfinite(values)
            np.testing.assert_array_equal(
                read[topic][name][finite], values[finite], err_msg=f"{topic}.{name}"
            )
            assert np.isnan(read[topic][name][~finite]).all()  # null reads as NaN
