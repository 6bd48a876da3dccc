"""Outputs told apart by the file they are, locked the same way; helper files that never meet a user's."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import pytest
from conftest import SM_DRAKE, cli
from mcap.writer import Writer

from sm_drake.files import CheckOutputs, LockOutputs, NewPartial, OutputError, WriteWhole
from sm_drake.log.mcap_repair import RepairMcapLog


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "my_cell.yaml"
    path.write_text("name: my_cell\n")
    return path


def test_an_output_that_is_an_input_by_another_name_is_refused(tmp_path, scenario):
    hard, soft = tmp_path / "hl.mcap", tmp_path / "sl.mcap"
    os.link(scenario, hard)
    soft.symlink_to(scenario.name)
    for output in (hard, soft, scenario):
        with pytest.raises(OutputError, match="given twice"):
            CheckOutputs(output, overwrite=True, inputs=[scenario])
    CheckOutputs(tmp_path / "new.mcap", overwrite=True, inputs=[scenario])  # another file: fine


def test_two_outputs_that_are_one_file_are_refused(tmp_path, scenario):
    hard = tmp_path / "hl.yaml"
    os.link(scenario, hard)
    with pytest.raises(OutputError, match="one file by two names"):
        CheckOutputs(scenario, hard, overwrite=True)
    folder_link = tmp_path / "here"
    folder_link.symlink_to(tmp_path)
    with pytest.raises(OutputError, match="given twice"):  # a file yet to be made, by two paths
        CheckOutputs(tmp_path / "new.mcap", folder_link / "new.mcap")


def test_the_packaged_default_scenario_is_an_input_of_run_without_scenario():
    from sm_drake.cli.commands import _InputFiles
    from sm_drake.cli.parser import MakeParser
    from sm_drake.load import scenario_path
    from sm_drake.scenario import DEFAULT_SCENARIO

    default = str(scenario_path(DEFAULT_SCENARIO))
    assert default in _InputFiles(MakeParser().parse_args(["run"]))
    assert default in _InputFiles(MakeParser().parse_args(["plan"]))


def test_a_file_is_locked_whatever_name_it_is_written_by(tmp_path):
    log = tmp_path / "a.mcap"
    log.write_bytes(b"the log being written")
    hard, soft = tmp_path / "hard.mcap", tmp_path / "soft.mcap"
    os.link(log, hard)
    soft.symlink_to(log.name)
    new = tmp_path / "new.mcap"
    folder_link = tmp_path / "here"
    folder_link.symlink_to(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    with LockOutputs(log, new):
        for other in (log, hard, soft, folder_link / "new.mcap", folder_link / "a.mcap"):
            with pytest.raises(OutputError, match="being written by another sm-drake"), LockOutputs(other):
                pass
        assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing beside the outputs
    with LockOutputs(hard, soft, folder_link / "new.mcap"):  # released: free again
        pass


def test_a_lock_never_touches_a_file_of_the_user_s_and_a_long_name_is_locked(tmp_path):
    out = tmp_path / "x.mcap"
    mine = tmp_path / ".x.mcap.lock"
    mine.write_text("my notes")
    with LockOutputs(out):
        pass
    assert mine.read_text() == "my notes"
    long = tmp_path / ("n" * 246 + ".mcap")  # 251 bytes: a legal name
    CheckOutputs(long)
    with LockOutputs(long):
        WriteWhole(long, "whole")
    assert long.read_text() == "whole"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, long.name])


def test_a_file_written_whole_never_replaces_a_user_s_partial_nor_writes_through_a_link(tmp_path):
    out = tmp_path / "page.html"
    mine = tmp_path / "page.html.partial"
    mine.write_text("my own file")
    WriteWhole(out, "the page")
    assert out.read_text() == "the page" and mine.read_text() == "my own file"
    outside = tmp_path / "outside.txt"
    outside.write_text("outside")
    link = tmp_path / "link.html"
    link.symlink_to(outside)
    WriteWhole(link, "the page")  # the link is replaced, its target kept
    assert outside.read_text() == "outside" and not link.is_symlink() and link.read_text() == "the page"
    helper = NewPartial(out)
    assert helper.name.startswith(".page.html.") and helper.name.endswith(".partial")
    assert helper.stat().st_size == 0 and helper != mine


def test_a_name_with_a_nul_byte_is_refused_in_one_line(tmp_path):
    with pytest.raises(OutputError, match="NUL byte"):
        CheckOutputs(str(tmp_path / "a\0b.mcap"))


def _killed_log(path):
    """An MCAP log without its footer, as a killed run leaves it."""
    with open(path, "wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start(profile="", library="test")
        schema = writer.register_schema("s", "jsonschema", b"{}")
        channel = writer.register_channel("/x", "json", schema)
        for i in range(3):
            writer.add_message(channel, i, b"{}", i)
    return path.read_bytes()  # no finish(): no footer


def test_repair_of_a_partial_named_log_into_its_own_name_keeps_its_input(tmp_path):
    damaged = tmp_path / "p.mcap.partial"
    data = _killed_log(damaged)
    report = RepairMcapLog(damaged, tmp_path / "p.mcap")
    assert report.messages == 3 and damaged.read_bytes() == data
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.mcap", "p.mcap.partial"]


@pytest.mark.slow
def test_a_run_onto_a_hard_link_of_its_scenario_is_refused_and_keeps_it(tmp_path):
    from sm_drake.load import scenario_path

    scenario = tmp_path / "my_cell.yaml"
    shutil.copy(scenario_path("arm4r_flower"), scenario)
    before = scenario.read_bytes()
    os.link(scenario, tmp_path / "hl.mcap")
    result = cli("run", "--scenario", scenario, "--out", tmp_path / "hl.mcap", "--overwrite")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "one file by two names" in result.stderr
    assert scenario.read_bytes() == before


@pytest.mark.slow
def test_figures_replace_a_link_in_their_folder_never_write_through_it(tmp_path):
    log = tmp_path / "short.mcap"
    assert cli("run", "--out", log, "--set", "simulation.duration_max=0.2").returncode == 1
    site = tmp_path / "site"
    assert cli("figures", log, "--out", site).returncode == 0
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"a file outside the folder")
    figure = sorted(site.glob("fig*.png"))[0]
    figure.unlink()
    figure.symlink_to(outside)
    (site / "index.html").unlink()
    (site / "index.html").symlink_to(outside)
    result = cli("figures", log, "--out", site, "--overwrite")
    assert result.returncode == 0, result.stderr
    assert outside.read_bytes() == b"a file outside the folder"
    assert not figure.is_symlink() and figure.read_bytes().startswith(b"\x89PNG")
    assert not any(p.name.endswith(".partial") for p in site.iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=["term", "hup", "int"])
def test_figures_stopped_by_a_signal_leave_every_file_whole(tmp_path, started, sig):
    import matplotlib.image

    log = tmp_path / "short.mcap"
    assert cli("run", "--out", log, "--set", "simulation.duration_max=0.5").returncode == 1
    site = tmp_path / "site"
    process = started([*SM_DRAKE, "figures", str(log), "--out", str(site)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(site.glob("fig*.png")) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    process.send_signal(sig)
    _, err = process.communicate(timeout=120)
    if process.returncode == 0:
        pytest.skip("the figures were all drawn before the signal came")
    assert process.returncode in (129, 130, 143) and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].endswith("nothing was left half-written")
    assert not any(p.name.endswith(".partial") for p in site.iterdir())
    for png in site.glob("*.png"):
        assert matplotlib.image.imread(png).size > 0  # whole: it reads
