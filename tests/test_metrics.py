"""A run's figures are computed once (sm_drake.run.metrics): the summary, the benchmarks' rows and
Monte Carlo's read the same numbers, after the scenario's own transient."""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from sm_drake.constraints import SigmaAlong
from sm_drake.load import LoadScenario
from sm_drake.run.metrics import AfterTransient, RunMetrics, TcpVelocity
from sm_drake.run.simulate import simulate
from sm_drake.run.summary import summarize
from sm_drake.studies.bench import BaselineRow, SmRow


def test_the_summary_and_the_benchmark_row_read_the_same_figures(short_run):
    summary, metrics, row = summarize(short_run), RunMetrics.OfRun(short_run), SmRow(short_run)
    assert summary.error_max == metrics.error_max == row["tracking_error_max_m"]
    assert summary.error_rms == metrics.error_rms == row["tracking_error_rms_m"]
    rrs = max(c.largest_sigma for c in summary.constraints if c.block == "redundancy_resolution")
    assert metrics.rrs_violation == row["rrs_violation"] == max(0.0, rrs)
    assert row["task_time_s"] == short_run.task_time


def _baseline(t, e_p, nv=6):
    ticks = len(t)
    return SimpleNamespace(
        t=t,
        signals={"e_p": e_p, "solve_time": np.full(ticks, 1e-5), "status": np.zeros(ticks)},
        workspace_sigma=np.full((ticks, 4), -0.1),
        configuration_sigma=np.full((ticks, 2), -0.1),
        qdot=np.zeros((ticks, nv)),
        task_time=None,
    )


@pytest.mark.parametrize(("transient", "error_max"), [(1.0, 0.001), (0.5, 0.3)])
def test_a_baseline_is_judged_after_the_scenarios_transient(transient, error_max):
    t = np.arange(0.0, 2.0, 0.1)
    e_p = np.zeros((len(t), 3))
    e_p[:, 0] = 0.001
    e_p[7, 0] = 0.3  # at t = 0.7 s: within a 1 s transient, after a 0.5 s one
    scenario = copy.deepcopy(LoadScenario())
    scenario.simulation.transient = transient
    assert BaselineRow(_baseline(t, e_p), scenario)["tracking_error_max_m"] == pytest.approx(error_max)


def test_a_run_shorter_than_the_transient_is_judged_whole():
    t = np.array([0.0, 0.1, 0.2])
    assert AfterTransient(t, 1.0).all() and AfterTransient(t, 0.1).tolist() == [False, False, True]


def test_the_captions_judge_the_claims_on_the_figures_of_the_summary_and_exit_6(tmp_path):
    """The figures' claims read the true robot from the log as the summary reads it from the run."""
    from sm_drake.studies.figure_claims import _TrueRobot
    from sm_drake.studies.figure_log import ReadLog

    path = tmp_path / "run.mcap"
    short = ["simulation.duration_max=0.3", "simulation.transient=0.1"]
    result = simulate(LoadScenario(overrides=short), log_path=path)
    t, q, qdot, kinematics, constraints = _TrueRobot(ReadLog(path))
    np.testing.assert_allclose(t, result.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(SigmaAlong(constraints, kinematics, q), result.configuration_sigma())
    np.testing.assert_array_equal(TcpVelocity(kinematics, q, qdot), result.tcp_velocity())
