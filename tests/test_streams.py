"""The standard streams as a user may leave them: closed, or unable to hold a name; one line, files whole."""

from __future__ import annotations

import os

import pytest
from conftest import cli
from mcap.reader import make_reader

pytestmark = pytest.mark.slow  # each starts the command

SHORT = ["--set", "simulation.duration_max=0.2"]


def _whole(log) -> int:
    with open(log, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def test_a_name_the_standard_output_cannot_encode_is_written_escaped(tmp_path):
    log = tmp_path / "é.mcap"
    result = cli("run", "--out", log, *SHORT, env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert "\\xe9.mcap" in result.stdout and _whole(log) > 0


@pytest.mark.parametrize(("closed", "code"), [(0, 1), (1, 74), (2, 1)], ids=["stdin", "stdout", "stderr"])
def test_a_closed_standard_stream_is_no_traceback_and_the_log_is_whole(tmp_path, closed, code):
    log = tmp_path / "run.mcap"
    result = cli("run", "--out", log, *SHORT, preexec_fn=lambda: os.close(closed))
    assert result.returncode == code, result.stderr
    assert "Traceback" not in (result.stderr or "")
    if closed == 1:
        assert result.stderr.strip().startswith("sm-drake: cannot write the standard output")
    assert _whole(log) > 0
