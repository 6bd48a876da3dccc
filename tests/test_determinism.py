"""The same scenario gives the same log, message for message."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import simulate

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds


def _records(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    return messages, metadata


def test_two_runs_write_identical_logs(tmp_path):
    scenario = LoadScenario(overrides=["simulation.duration_max=1.0"])
    paths = [tmp_path / "first.mcap", tmp_path / "second.mcap"]
    for path in paths:
        simulate(scenario, log_path=path)
    first, second = (_records(p) for p in paths)
    assert len(first[0]) > 8 * 2001  # eight channels every tick, /tf and /scene
    assert first[0] == second[0]  # message for message: topic, time and bytes
    assert first[1] == second[1]
