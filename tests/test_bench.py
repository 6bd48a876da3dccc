"""The benchmark cannot rot: --quick runs in the suite; the QP baseline's constraints hold."""

from __future__ import annotations

import json
import re
import sys

import numpy as np
import pytest
from conftest import cli

from sm_drake.load import LoadScenario
from sm_drake.studies import bench_report, peers
from sm_drake.studies.baselines import SimulateBaseline

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds


def test_bench_quick_writes_its_report(tmp_path):
    result = cli("bench", "--quick", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "bench.json").read_text())
    algorithms = {"speed_auto_regulation", "path_conditioning", "redundancy_resolution"}
    assert set(report["algorithms"]) == algorithms
    for row in report["algorithms"].values():
        assert 0 < row["function"]["median_us"] <= row["function"]["p99_us"]
        assert row["update"]["median_us"] > 0
        assert row["kernels"] == "compiled" and 0 < row["kernel"]["median_us"] < row["function"]["median_us"]
    assert report["run"]["ticks"] == 3001 and report["run"]["real_time_factor_no_log"] > 0
    assert report["control_tick"]["sm"]["median_us"] > 0 and report["control_tick"]["qp"]["median_us"] > 0
    assert set(report["baselines"]) == {"sm", "qp", "diffik"}
    assert list(report["growth"]) == ["28", "118"]  # the paper's 18 constraints plus 10 and 100
    run = report["run"]
    assert run["real_time_factor_offline"] > run["real_time_factor_offline_simulator"] > 0
    assert run["main_loop_speedup"] > 1 and run["real_time_factor_plan"] > 0
    mc = report["montecarlo"]
    assert mc["runs"] == 2 and mc["runs_per_minute"] > 0
    assert not any(outcome.startswith("error") for outcome in mc["outcomes"])  # 0.3 s runs: incomplete
    table = (tmp_path / "bench.md").read_text()
    assert "| path_conditioning |" in table and "Command: `sm-drake bench --quick`" in table
    assert re.search(
        r"\| start-up to the first tick: .* \| [\d.]+ s / [\d.]+ s / [\d.]+ s; `sm-drake run`", table
    )
    if peers.Available():  # the peers extra: the tick against mink, on both robots
        for row in report["peers"]["robots"].values():
            assert row["sm"]["mean_us"] > row["sm_floor"]["mean_us"] > 0 and row["mink_alone"]["mean_us"] > 0
            # the compiled Main Loop's tick: the kinematics at a new sample cost more than a held tick
            compiled = row["sm_compiled"]
            assert 0 < compiled["held_us"] < compiled["new_sample_us"] < row["sm_floor"]["mean_us"]
        assert "| panda_wall_painting |" in table and "What bounds the diagram's" in table
    else:
        assert report["peers"] == {"skipped": peers.SKIPPED} and peers.SKIPPED in table


def test_bench_without_the_peers_extra_says_so(monkeypatch):
    """Without mink the peers rows are one line in the report, and the rest of it stands."""
    monkeypatch.setitem(sys.modules, "mink", None)  # import mink fails, as where it is not installed
    assert not peers.Available()
    section = peers.BenchPeers(quick=True)
    assert section == {"skipped": peers.SKIPPED}
    assert bench_report._Peers(section) == ["", peers.SKIPPED]


def test_qp_baseline_holds_its_constraints():
    """On a short run the QP keeps every plane, limit and speed bound, where DiffIK does not."""
    scenario = LoadScenario(overrides=["simulation.duration_max=2.0"])
    qp = SimulateBaseline(scenario, "qp")
    after = qp.t > 1.0
    assert qp.signals["status"].sum() == 0  # every QP solved
    assert qp.configuration_sigma[after].max() <= 1e-3
    assert qp.workspace_sigma[after].max() <= 1e-3
    # The bounds on the command itself, within OSQP's default tolerances (eps_abs = eps_rel = 1e-3).
    assert np.abs(qp.signals["qdot_d"]).max() <= 1.0 + 5e-3
    # The constraints were binding: the QP had something to hold.
    assert qp.configuration_sigma[after].max() > -0.01
    diffik = SimulateBaseline(scenario, "diffik")
    assert diffik.configuration_sigma[diffik.t > 1.0].max() > 0.01  # it cannot see the walls
