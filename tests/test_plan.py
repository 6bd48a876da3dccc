"""Offline, hybrid and open-loop execution (Section 6): plans made, saved, loaded, refused, executed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cases import LITERAL, UNREACHABLE
from conftest import SM_DRAKE, cli

from sm_drake.load import LoadScenario
from sm_drake.plan.execution import ExecuteHybrid, ReplayOpenLoop
from sm_drake.plan.file import LoadPlan
from sm_drake.plan.offline import MakePlan
from sm_drake.plan.plan import PlanError
from sm_drake.plan.requirements import RequireMatchingScenario
from sm_drake.run.metrics import CONSTRAINT_TOLERANCE, SPEED_TOLERANCE
from sm_drake.scenario import ScenarioError

SATURATED = ["limits.saturate_commands=true"]
# Dynamics off by 10 %: the joint controller's model of every body 10 % heavier than the plant.
HEAVIER = ["perturbation.mass_scales=[1.1, 1.1, 1.1, 1.1, 1.1, 1.1, 1.1]"]


def _check(plan, start: str):
    return next(check for check in plan.checks if check.name.startswith(start))


@pytest.fixture(scope="module")
def default_plan(tmp_path_factory):
    """The paper's scenario planned offline, saved as MCAP and CSV."""
    folder = tmp_path_factory.mktemp("plan")
    plan, result = MakePlan(LoadScenario(), out=folder / "plan.mcap", csv_path=folder / "plan.csv")
    return plan, result, folder


@pytest.fixture(scope="module")
def literal_plan(tmp_path_factory):
    """The Main Loop as printed (phi_RR from the sampled qdot, no cap): joint 4 rings, the check fails."""
    folder = tmp_path_factory.mktemp("literal")
    plan, _ = MakePlan(
        LoadScenario(overrides=LITERAL), out=folder / "plan.mcap", csv_path=folder / "plan.csv"
    )
    return plan, folder


@pytest.fixture(scope="module")
def saturated_plan(tmp_path_factory):
    """The paper's scenario with Section 6's saturation of the commands, planned offline."""
    folder = tmp_path_factory.mktemp("saturated")
    plan, _ = MakePlan(LoadScenario(overrides=SATURATED), out=folder / "plan.mcap")
    return plan


@pytest.mark.slow
def test_offline_plan_of_the_default_scenario_passes_without_saturating_the_commands(default_plan):
    """The paper's scenario as it is (saturate_commands off) plans within every limit."""
    plan, result, folder = default_plan
    from layouts import CheckLayout

    from sm_drake.log.foxglove_layout import LayoutOf
    from sm_drake.log.mcap_reader import ReadSignalLog

    signals = ReadSignalLog(folder / "plan.mcap")  # the plan file's layout: the plan and its offline run
    assert CheckLayout(LayoutOf(signals), signals) >= 50
    assert result.handles.offline and result.completed
    assert not result.scenario.limits.saturate_commands
    assert plan.passed, plan.failures()
    # The same tolerances as the online run's tests (tests/test_case_study.py).
    assert _check(plan, "task completed").passed
    assert _check(plan, "workspace").value <= CONSTRAINT_TOLERANCE
    assert _check(plan, "configuration").value <= CONSTRAINT_TOLERANCE
    assert _check(plan, "tcp speed").value <= 0.6 * (1 + SPEED_TOLERANCE)
    assert _check(plan, "joint speed").value <= 1.0  # measured: 1 rad/s, joint 4 (the command capped there)
    # One sample per 5 ms up to the end of the task.
    assert np.allclose(np.diff(plan.t), 0.005)
    assert plan.t[-1] <= plan.task_time < plan.t[-1] + 0.005


@pytest.mark.slow
def test_the_integrator_robot_is_exact(default_plan):
    """q_(k+1) = q_k + T_R qdot_d_k: Section 6's robot model, with no integration error."""
    plan, _, _ = default_plan
    np.testing.assert_allclose(plan.q[1:], plan.q[:-1] + plan.period * plan.qdot_d[:-1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plan.q[0], LoadScenario().robot.q0)


@pytest.mark.slow
def test_plans_reload_from_mcap_and_csv(default_plan):
    plan, _, folder = default_plan
    for path in (folder / "plan.mcap", folder / "plan.csv"):
        loaded = LoadPlan(path)
        for name in ("t", "lam", "q", "qdot_d"):
            np.testing.assert_array_equal(getattr(loaded, name), getattr(plan, name), err_msg=str(path))
        assert loaded.joints == plan.joints and loaded.period == plan.period
        assert [c.format() for c in loaded.checks] == [c.format() for c in plan.checks]
        RequireMatchingScenario(loaded, LoadScenario())  # the scenario travels with the plan


@pytest.mark.slow
def test_saturated_plan_passes_every_check_and_replays_open_loop_with_a_small_deviation(
    saturated_plan, tmp_path
):
    plan = saturated_plan
    assert plan.passed, plan.failures()
    log = tmp_path / "open_loop.mcap"
    replay = ReplayOpenLoop(plan, LoadScenario(overrides=SATURATED), log_path=log)
    comparison = replay.comparison
    assert comparison.samples == len(plan.t)
    # Measured: 6.8 mm at most (t = 6.385 s), 4.1 mm RMS.
    assert comparison.tcp_deviation < 0.010
    assert comparison.tcp_deviation_rms < 0.006
    assert comparison.joint_deviation < 0.02
    # Its log draws the robot in 3D as a run's does (the plan's tcp as its path, the planes), and
    # its layout resolves in it.
    from layouts import CheckLayout
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from sm_drake.log.foxglove_layout import LayoutOf
    from sm_drake.log.mcap_reader import ReadSignalLog

    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        (_, _, _, scene), *_ = reader.iter_decoded_messages(topics=["/scene/static"])
        tf = sum(1 for _ in reader.iter_messages(topics=["/tf"]))
    ids = {e.id for e in scene.entities}
    assert {"robot/link6", "path/original", "planes/pca/0", "planes/rrs/0"} <= ids
    assert tf >= 100 * plan.t[-1]  # 100 Hz over the replay
    signals = ReadSignalLog(log)
    layout = LayoutOf(signals)
    assert CheckLayout(layout, signals) >= 12
    assert {"Plot!replayed_qdot", "3D!sm_drake"} <= set(layout["configById"])


@pytest.mark.slow
def test_hybrid_execution_on_a_perturbed_plant_completes_with_constraints_held(saturated_plan, tmp_path):
    scenario = LoadScenario(overrides=SATURATED + HEAVIER)
    log = tmp_path / "hybrid.mcap"
    result, comparison = ExecuteHybrid(saturated_plan, scenario, log_path=log)
    assert result.completed
    after = result.t > scenario.simulation.transient
    assert result.configuration_sigma()[after].max() <= CONSTRAINT_TOLERANCE
    assert result.signals["path_conditioning"]["sigma"].max() <= CONSTRAINT_TOLERANCE
    # Measured: 2.5 mm from the plan at equal lambda after 1 s, 0.16 s slower.
    assert comparison.tcp_deviation < 0.005
    assert abs(comparison.task_time - comparison.plan_task_time) < 0.5
    # The log holds the plan beside the execution, marked as a reference (not loadable as a plan),
    # and the plan layout for Foxglove plots both from it.
    with pytest.raises(PlanError, match="log of a plan's execution"):
        LoadPlan(log)
    from layouts import TOOLS, CheckLayout

    from sm_drake.log.foxglove_layout import LayoutOf
    from sm_drake.log.mcap_reader import ReadSignalLog

    signals = ReadSignalLog(log)
    assert CheckLayout("foxglove_plan_layout.json", signals) >= 16
    # The shipped plan layout is the one sm-drake layout makes from a hybrid log.
    assert json.loads((TOOLS / "foxglove_plan_layout.json").read_text()) == LayoutOf(signals)


@pytest.mark.slow
def test_the_literal_main_loop_plans_with_joint_4_above_its_limit(literal_plan):
    """phi_RR from the sampled qdot rings offline as online (docs/choices.md): the check says so."""
    plan, _ = literal_plan
    joints = _check(plan, "joint speed")
    assert not plan.passed and not joints.passed and "joint 4" in joints.detail


@pytest.mark.slow
def test_a_plan_for_another_scenario_or_robot_is_refused_before_anything_runs(
    default_plan, literal_plan, tmp_path
):
    plan, _, _ = default_plan
    log = tmp_path / "never.mcap"
    with pytest.raises(PlanError, match=r"path\.radius is 0\.255 in the plan, 0\.2 here"):
        ExecuteHybrid(plan, LoadScenario(overrides=["path.radius=0.2"]), log_path=log)
    with pytest.raises(PlanError, match="made for robot package://sm_drake/puma560"):
        ReplayOpenLoop(plan, LoadScenario("arm4r_flower"), log_path=log)
    # A plan that failed its check is not executed either, and the message names the remedy.
    failed, _ = literal_plan
    with pytest.raises(PlanError, match=r"joint speed.*saturate_commands=true"):
        ExecuteHybrid(failed, LoadScenario(overrides=LITERAL), log_path=log)
    assert not log.exists()


@pytest.mark.slow
def test_a_field_that_does_not_shape_the_plan_may_differ(default_plan):
    plan, _, _ = default_plan
    RequireMatchingScenario(plan, LoadScenario(overrides=[*HEAVIER, "spray_gun.error_threshold=0.02"]))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not a plan"),
        (b"t,q\n1,2\n", "not a plan"),
        (b"\x89MCAP0\r\n\x00\x01", "not a readable MCAP log"),
    ],
)
def test_damaged_or_foreign_files_are_refused_in_one_line(tmp_path, content, message):
    path = tmp_path / ("plan.csv" if content[:1] != b"\x89" else "plan.mcap")
    path.write_bytes(content)
    with pytest.raises(PlanError, match=message) as error:
        LoadPlan(path)
    assert "\n" not in str(error.value)


def test_an_online_log_is_not_a_plan(tmp_path):
    from sm_drake.run.simulate import simulate

    log = tmp_path / "online.mcap"
    simulate(LoadScenario(overrides=["simulation.duration_max=0.05"]), log_path=log)
    with pytest.raises(PlanError, match="not a plan"):
        LoadPlan(log)


@pytest.mark.slow
def test_a_truncated_csv_plan_is_refused(default_plan, tmp_path):
    _, _, folder = default_plan
    lines = (folder / "plan.csv").read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.csv"
    cut.write_text("".join(lines[:-3]) + lines[-3][: len(lines[-3]) // 2])
    with pytest.raises(PlanError):
        LoadPlan(cut)


@pytest.mark.slow
def test_cli_refuses_without_losing_anything(default_plan, literal_plan, tmp_path):
    _, _, folder = default_plan
    existing = tmp_path / "existing.mcap"
    existing.write_bytes(b"keep me")
    result = cli("plan", "--out", str(existing))
    assert result.returncode == 2 and "exists" in result.stderr and existing.read_bytes() == b"keep me"
    result = cli("run", "--open-loop")
    assert result.returncode == 2 and "--plan FILE" in result.stderr
    plan_csv = str(folder / "plan.csv")
    fresh = tmp_path / "fresh.mcap"
    result = cli("run", "--plan", plan_csv, "--set", "path.radius=0.2", "--out", str(fresh))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "another scenario" in result.stderr
    assert not fresh.exists()
    result = cli("run", "--plan", plan_csv, "--out", str(existing))  # outputs first: nothing runs
    assert result.returncode == 2 and "exists" in result.stderr and existing.read_bytes() == b"keep me"
    result = cli("run", "--plan", str(tmp_path / "missing.csv"))
    assert result.returncode == 2 and "no plan" in result.stderr
    page = tmp_path / "page.html"  # refused before anything ran: no replay page either
    failed_csv = str(literal_plan[1] / "plan.csv")
    result = cli("run", "--plan", failed_csv, "--html", str(page), "--out", str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "failed its check" in result.stderr and not page.exists()


@pytest.mark.slow
def test_a_plan_opens_like_a_log_with_its_3d_scene_and_figures(default_plan, tmp_path):
    from mcap.reader import make_reader

    from sm_drake.studies.figures import DrawFigures

    _, result, folder = default_plan
    with open(folder / "plan.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {c.topic: summary.statistics.channel_message_counts[i] for i, c in summary.channels.items()}
    assert counts["/plan"] == len(LoadPlan(folder / "plan.mcap").t)
    assert counts["/kinematic_robot"] == counts["/robot"] == len(result.t)
    assert "/joint_controller" not in counts and counts["/tf"] > 0  # the robot drawn from the integrator
    paths = DrawFigures(folder / "plan.mcap", tmp_path / "figures")
    assert len(paths) == 7 + 1  # Figs. 5, 7-12 and the page: no torques offline
    assert "Not in this log" in paths[-1].read_text()


@pytest.mark.slow
def test_run_with_a_plan_runs_the_plan_scenario_with_overrides_on_top(saturated_plan):
    result = cli(
        "run", "--plan", saturated_plan.source, "--set", "spray_gun.error_threshold=0.02", "--print-scenario"
    )
    assert result.returncode == 0, result.stderr
    assert "saturate_commands: true" in result.stdout  # from the plan, not the packaged default
    assert "error_threshold: 0.02" in result.stdout


@pytest.mark.slow
def test_a_csv_plan_cut_at_a_line_is_refused(default_plan, tmp_path):
    _, _, folder = default_plan
    lines = (folder / "plan.csv").read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.csv"
    cut.write_text("".join(lines[:-100]))  # whole lines: only the sample count tells
    with pytest.raises(PlanError, match=r"samples of the \d+ it was written with"):
        LoadPlan(cut)


@pytest.mark.slow
def test_bad_input_to_a_replay_or_a_hybrid_run_stops_before_anything_runs(saturated_plan, tmp_path):
    log = tmp_path / "never.mcap"
    scenario = LoadScenario(overrides=[*SATURATED, "simulation.integrator_accuracy=-1"])
    with pytest.raises(ScenarioError, match=r"simulation\.integrator_accuracy"):
        ReplayOpenLoop(saturated_plan, scenario, log_path=log)
    with pytest.raises(PlanError, match="within the 20 s transient"):
        ExecuteHybrid(
            saturated_plan, LoadScenario(overrides=[*SATURATED, "simulation.transient=20"]), log_path=log
        )
    assert not log.exists()


@pytest.mark.slow
def test_a_plan_run_that_stops_keeps_the_earlier_plan(tmp_path):
    out = tmp_path / "arm.plan.mcap"
    out.write_bytes(b"the earlier plan")
    args = ["plan", "--scenario", "arm4r_flower", "--out", str(out), "--overwrite"]
    for override in UNREACHABLE:
        args += ["--set", override]
    result = cli(*args)
    assert result.returncode == 4, result.stderr
    assert out.read_bytes() == b"the earlier plan"
    partial = Path(result.stderr.split("the offline run's log: ")[1].splitlines()[0])
    assert partial.parent == tmp_path and partial.name.startswith(".arm.plan.mcap.")
    assert partial.stat().st_size > 0


@pytest.mark.slow
def test_an_edited_plan_is_refused(default_plan, tmp_path):
    """A plan's file carries a SHA-256 of its samples, checks and scenario: an edited one is refused."""
    _, _, folder = default_plan
    lines = (folder / "plan.csv").read_text().splitlines(keepends=True)
    samples = [k for k, line in enumerate(lines) if not line.startswith("#")][1:]  # after the column names
    k = samples[len(samples) // 2]
    cells = lines[k].rstrip("\n").split(",")
    faster = [*cells[:-3], repr(100 * float(cells[-3])), *cells[-2:]]  # joint 4's qdot_d, 100 times
    edits = {
        "velocities": [*lines[:k], ",".join(faster) + "\n", *lines[k + 1 :]],
        "checks": [  # the joint-speed check's limit raised: a failing plan would pass
            line.replace('limit\\": 1.05', 'limit\\": 99.0') if line.startswith("# checks:") else line
            for line in lines
        ],
    }
    for name, edited in edits.items():
        path = tmp_path / f"{name}.csv"
        path.write_text("".join(edited))
        assert path.read_text() != "".join(lines)
        with pytest.raises(PlanError, match="does not match its sha256 digest"):
            LoadPlan(path)


def _Rewritten(source: Path, target: Path, edit) -> None:
    """A copy of the MCAP file ``source`` with each /plan message's JSON passed through ``edit``."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(source, "rb") as f_in, open(target, "wb") as f_out:
        reader = make_reader(f_in)
        summary = reader.get_summary()
        writer = Writer(f_out)
        writer.start(profile=reader.get_header().profile, library="test")
        schemas = {i: writer.register_schema(s.name, s.encoding, s.data) for i, s in summary.schemas.items()}
        channels = {
            i: writer.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata)
            for i, c in summary.channels.items()
        }
        for _, channel, message in reader.iter_messages(log_time_order=False):
            data = message.data
            if channel.topic == "/plan":
                data = json.dumps(edit(json.loads(data))).encode()
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        writer.finish()


@pytest.mark.slow
def test_a_plan_whose_tcp_positions_were_moved_is_refused(default_plan, tmp_path):
    """Every sample of /plan counts: moving each tcp position by 0.1 m is an edit, refused."""
    _, _, folder = default_plan
    same, moved = tmp_path / "same.mcap", tmp_path / "moved.mcap"
    _Rewritten(folder / "plan.mcap", same, lambda sample: sample)
    LoadPlan(same)  # a faithful copy loads
    _Rewritten(folder / "plan.mcap", moved, lambda sample: {**sample, "p": [x + 0.1 for x in sample["p"]]})
    with pytest.raises(PlanError, match="its tcp positions p are not those of its q"):
        LoadPlan(moved)


@pytest.mark.slow
def test_an_open_loop_replay_streams_live_to_a_connected_client(saturated_plan, tmp_path):
    from test_live import AssertStreamed, Logged, Serve, _FreePort

    port, log = _FreePort(), tmp_path / "open_loop.mcap"
    command = [*SM_DRAKE, "run", "--plan", saturated_plan.source, "--open-loop"]
    command += ["--foxglove", "--port", str(port), "--realtime", "--out", str(log)]  # the client in time
    _, received, _, returncode, stderr = Serve(command, port)
    assert returncode == 0, stderr
    logged = Logged(log)
    assert set(received) <= set(logged)
    for topic in ("/plan_player", "/joint_controller", "/robot", "/tf"):
        AssertStreamed(logged[topic], received[topic], topic, within=1.0)
