"""Every output of a command is checked before anything runs; success means within the limits."""

from __future__ import annotations

import os
import subprocess

import pytest
from conftest import SM_DRAKE, cli

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

SHORT = ["--set", "simulation.duration_max=0.2"]


def _refused(result: subprocess.CompletedProcess, words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_one_file_for_two_outputs_is_refused_before_anything_runs(tmp_path):
    same = tmp_path / "a.x"
    _refused(cli("run", "--out", str(same), "--html", str(same), *SHORT), "given twice")
    _refused(cli("plan", "--out", str(same), "--csv", str(same), *SHORT), "given twice")
    assert not same.exists() and list(tmp_path.iterdir()) == []


def test_an_output_that_cannot_be_written_is_refused_before_anything_runs(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    _refused(cli("run", "--no-log", "--html", str(blocker / "page.html"), *SHORT), "is not a folder")
    _refused(
        cli("plan", "--out", str(tmp_path / "p.mcap"), "--csv", str(blocker / "p.csv")), "is not a folder"
    )
    dangling = tmp_path / "link.mcap"
    os.symlink(tmp_path / "nowhere" / "x.mcap", dangling)
    _refused(cli("run", "--out", str(dangling), *SHORT), f"{dangling} is a symbolic link to nothing")
    assert blocker.read_text() == "keep me" and sorted(p.name for p in tmp_path.iterdir()) == [
        "file",
        "link.mcap",
    ]


def test_figures_never_replace_a_folder_s_files_unless_asked(tmp_path):
    log = tmp_path / "short.mcap"
    assert cli("run", "--out", str(log), *SHORT).returncode == 1  # not completed in 0.2 s; its log is whole
    out = tmp_path / "mine"
    out.mkdir()
    (out / "index.html").write_text("my page")
    _refused(cli("figures", str(log), "--out", str(out)), "already holds index.html")
    assert (out / "index.html").read_text() == "my page" and len(list(out.iterdir())) == 1
    assert cli("figures", str(log), "--out", str(out), "--overwrite").returncode == 0
    assert "Fig. 12" in (out / "index.html").read_text()


def test_a_run_that_completes_outside_its_limits_exits_6_and_says_which(tmp_path):
    """A plane the path always breaks is not a success."""
    plane = "path_conditioning.constraints=[!Plane {name: w, normal: [1.0, 0.0, 0.0], offset: 0.3, K: 0.03}]"
    log = tmp_path / "broken.mcap"
    result = cli("run", "--out", str(log), "--set", plane, "--set", "path.lambda_end=0.3")
    assert result.returncode == 6, result.stderr
    assert "task completed" in result.stdout
    last = result.stderr.splitlines()[-1]  # after the progress lines
    assert last.startswith("sm-drake: the task completed outside its limits: workspace constraints")
    assert "(w)" in last and log.exists()


def test_a_scenario_that_gives_a_key_twice_is_refused(tmp_path):
    scenario = tmp_path / "twice.yaml"
    scenario.write_text("name: twice\npath:\n  radius: 0.2\n  radius: 0.3\n")
    _refused(cli("run", "--no-log", "--scenario", str(scenario)), "line 4: key 'radius' given twice")


def test_repair_of_a_file_with_nothing_to_recover_is_an_error(tmp_path):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + os.urandom(4096))
    _refused(cli("repair", str(garbage)), "no whole message to recover")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.mcap"]
    existing = tmp_path / "existing.mcap"
    existing.write_bytes(b"keep me")
    result = cli("repair", str(garbage), "--out", str(existing))
    _refused(result, "repair never overwrites")
    assert "--overwrite" not in result.stderr and existing.read_bytes() == b"keep me"


@pytest.mark.parametrize("mode", ["run", "plan"])
def test_the_default_scenario_succeeds_within_its_limits(mode, tmp_path):
    """The packaged scenario meets its own limits: exit 0 (not 6) online and offline."""
    result = cli(mode, "--out", str(tmp_path / "x.mcap"), "--scenario", "arm4r_flower")
    assert result.returncode == 0, result.stderr


def test_a_file_another_sm_drake_is_writing_is_refused_even_with_overwrite(tmp_path):
    """Of two runs told to write one file, the second is refused: neither leaves it corrupt."""
    from sm_drake.files import LockOutputs

    log = tmp_path / "shared.mcap"
    with LockOutputs(log):  # as a first run holds it
        for command in ("run", "plan"):
            result = cli(command, "--out", str(log), "--overwrite", *SHORT)
            _refused(result, f"{log} is being written by another sm-drake")
        assert list(tmp_path.iterdir()) == []  # the lock is kept elsewhere: nothing beside the file
    assert cli("run", "--out", str(log), "--overwrite", *SHORT).returncode == 1  # free again: runs


def test_a_standard_output_that_cannot_be_written_is_not_bad_input(tmp_path):
    """A full device or a closed pipe on stdout is exit 74, and the log is whole."""
    log = tmp_path / "run.mcap"
    with open("/dev/full", "w") as full:
        result = cli("run", "--out", str(log), *SHORT, stdout=full)
    assert result.returncode == 74, result.stderr
    last = result.stderr.splitlines()[-1]
    assert last == (
        "sm-drake: cannot write the standard output (No space left on device); what the command wrote "
        "to files is complete"
    )
    assert "Traceback" not in result.stderr
    from sm_drake.studies.figure_log import ReadLog

    assert len(ReadLog(log).t["/path_source"]) == 401  # the whole 0.2 s, every tick
    closed = subprocess.Popen([*SM_DRAKE, "model"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    closed.stdout.close()  # the reader goes away before the first line
    _, errors = closed.communicate(timeout=120)
    assert closed.returncode == 74 and b"(Broken pipe)" in errors and b"Traceback" not in errors


def _run_with_file_size_limit(limit: int, *args: str) -> subprocess.CompletedProcess:
    """sm-drake with RLIMIT_FSIZE: a write past ``limit`` bytes fails (EFBIG), as on a full disk."""
    import resource
    import signal

    def limit_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # fail the write instead of killing the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return cli(*args, preexec_fn=limit_files)


def test_a_log_that_cannot_be_written_is_one_line_and_keeps_what_reached_it(tmp_path):
    """A full disk is one line and exit 74 (not a line per message, nor a traceback); what reached the
    log is kept."""
    log = tmp_path / "full.mcap"
    result = _run_with_file_size_limit(
        300_000, "run", "--out", str(log), "--set", "simulation.duration_max=1"
    )
    assert result.returncode == 74, result.stderr
    errors = [line for line in result.stderr.splitlines() if not line.startswith("  t =")]
    assert len(errors) == 1 and errors[0].startswith(f"sm-drake: the log {log} could not be written ("), (
        errors
    )
    assert "Traceback" not in result.stderr
    repaired = tmp_path / "repaired.mcap"
    recovered = cli("repair", str(log), "--out", str(repaired))
    assert recovered.returncode == 0 and "recovered" in recovered.stdout and repaired.exists()
    # Full from the first byte: nothing to recover, so no file is left to block the next run.
    empty = tmp_path / "empty.mcap"
    result = _run_with_file_size_limit(100, "run", "--out", str(empty), *SHORT)
    assert result.returncode == 74 and "could not be written" in result.stderr
    assert not empty.exists()


def test_an_output_that_fails_after_the_run_is_an_io_error_and_the_log_is_kept(tmp_path):
    """The replay page and the layout are written after the run: their failure (a full disk, here a
    file-size limit) is exit 74 in one line, no helper file left, the log whole."""
    log, page = tmp_path / "run.mcap", tmp_path / "page.html"
    result = _run_with_file_size_limit(600_000, "run", "--out", log, "--html", page, "--layout", *SHORT)
    assert result.returncode == 74, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith(f"sm-drake: the run ended, but {page} could not be written"), result.stderr
    assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
    assert cli("layout", log, "--out", tmp_path / "x.json").returncode == 0  # the log reads whole


def test_bench_refuses_its_outputs_before_measuring(tmp_path):
    (tmp_path / "bench.md").write_text("my earlier report")
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out, words in ((tmp_path, "bench.md exists; pass --overwrite"), (blocker / "sub", "is not a folder")):
        result = cli("bench", "--quick", "--out", out)
        _refused(result, words)
        assert "measuring" not in result.stderr
    assert (tmp_path / "bench.md").read_text() == "my earlier report"
