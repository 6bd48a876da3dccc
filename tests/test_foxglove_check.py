"""Every message of sm-drake's logs, checked by Foxglove's own TypeScript packages (tools/foxglove_check):
@mcap/core reads the file, protobufjs decodes each message by the schema the log carries, ajv validates
the foxglove.* ones against @foxglove/schemas' published JSON schemas, the sm_drake.* ones as numbers
of fixed lengths, the JSON ones against the log's own schema."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from sm_drake.load import LoadScenario
from sm_drake.plan.execution import ReplayOpenLoop
from sm_drake.plan.offline import MakePlan
from sm_drake.run.simulate import simulate

CHECK = Path(__file__).resolve().parents[1] / "tools" / "foxglove_check"
NODE = shutil.which("node")
READY = NODE is not None and (CHECK / "node_modules").is_dir()
# .ci/run sets this (make test installs the packages with npm), so CI cannot skip these tests.
REQUIRED = os.environ.get("SM_DRAKE_REQUIRE_NODE") == "1"
pytestmark = [
    pytest.mark.slow,  # each test runs the scheme and checks its log with Node.js
    pytest.mark.skipif(not READY and not REQUIRED, reason="Node.js or tools/foxglove_check's packages"),
]

SHORT = "simulation.duration_max=0.5"


def _Check(log: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [NODE or "node", str(CHECK / "check.mjs"), str(log)], capture_output=True, text=True
    )


def _Counts(log: Path) -> dict[str, int]:
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: summary.statistics.channel_message_counts[i] for i, c in summary.channels.items()}


@pytest.fixture(scope="module")
def plan_logs(tmp_path_factory):
    """A short plan (it fails its check, but is written) and its open-loop replay."""
    folder = tmp_path_factory.mktemp("check")
    scenario = LoadScenario(overrides=[SHORT])
    plan, _ = MakePlan(scenario, out=folder / "plan.mcap")
    ReplayOpenLoop(plan, scenario, log_path=folder / "open_loop.mcap")
    return folder / "plan.mcap", folder / "open_loop.mcap"


@pytest.mark.parametrize("scenario", ["puma560_spray_painting", "panda_wall_painting"])
def test_a_runs_log_is_valid_for_foxglove_message_for_message(tmp_path, scenario):
    log = tmp_path / "run.mcap"
    simulate(LoadScenario(scenario, overrides=[SHORT]), log_path=log)
    result = _Check(log)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == _Counts(log)  # every message of every channel was checked


def test_a_plan_and_an_open_loop_log_are_valid_for_foxglove(plan_logs):
    for log in plan_logs:
        result = _Check(log)
        assert result.returncode == 0, result.stderr
        checked = json.loads(result.stdout)
        assert checked == _Counts(log) and "/plan" in checked and "/scene" in checked


def test_a_meshed_robot_scene_is_valid_for_foxglove(tmp_path):
    """A ModelPrimitive holding an OBJ file, as RobotEntities writes it for a robot made of meshes."""
    import foxglove
    from foxglove.channels import SceneUpdateChannel
    from foxglove.messages import SceneUpdate
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from sm_drake.log.foxglove_entities import RobotEntities

    mesh = tmp_path / "tetra.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    model = f"""<?xml version="1.0"?><sdf version="1.9"><model name="m"><link name="arm">
      <inertial><mass>1</mass></inertial>
      <visual name="v"><geometry><mesh><uri>file://{mesh}</uri></mesh></geometry></visual>
    </link></model></sdf>"""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    (instance,) = Parser(plant).AddModelsFromString(model, "sdf")
    plant.Finalize()
    log = tmp_path / "meshed.mcap"
    context = foxglove.Context()
    writer = foxglove.open_mcap(log, context=context)
    SceneUpdateChannel("/scene", context=context).log(
        SceneUpdate(entities=RobotEntities(plant, scene_graph, instance))
    )
    writer.close()
    result = _Check(log)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == {"/scene": 1}


def test_the_check_finds_what_foxglove_s_schema_refuses(tmp_path):
    """The check refuses what Foxglove's schema refuses: a scene entity without its lifetime."""
    import foxglove
    from foxglove.channels import SceneUpdateChannel
    from foxglove.messages import SceneEntity, SceneUpdate, Timestamp

    log = tmp_path / "bad.mcap"
    context = foxglove.Context()
    writer = foxglove.open_mcap(log, context=context)
    entity = SceneEntity(id="no lifetime", timestamp=Timestamp(sec=0, nsec=0))
    SceneUpdateChannel("/scene", context=context).log(SceneUpdate(entities=[entity]), log_time=0)
    writer.close()
    result = _Check(log)
    assert result.returncode == 1
    assert "lifetime" in result.stderr and result.stderr.startswith("foxglove check: /scene at 0 ns")


def _StampedLog(path: Path, shift_ns: int = 0) -> None:
    """A channel of RowCodec's messages, each stamped with its log time (+ ``shift_ns``)."""
    import foxglove
    import numpy as np

    from sm_drake.blocks.signals import SignalLayout
    from sm_drake.log.protobuf_rows import RowCodec

    codec = RowCodec("stamped", SignalLayout([("a", None), ("v", 3), ("none", 0)]))
    times = np.array([0, 500_000, 1_000_000_000, 1_500_000_000, 128 * 10**9 + 2**28], dtype=np.int64)
    rows = np.arange(len(times) * 4, dtype=float).reshape(len(times), 4)
    context = foxglove.Context()
    writer = foxglove.open_mcap(path, context=context)
    schema = foxglove.Schema(name=codec.name, encoding="protobuf", data=codec.schema)
    channel = foxglove.Channel("/stamped", schema=schema, message_encoding="protobuf", context=context)
    for message, t in zip(codec.Encode(rows, times + shift_ns), times.tolist(), strict=True):
        channel.log(message, log_time=t)
    writer.close()


def test_a_messages_timestamp_is_its_log_time_for_foxglove(tmp_path):
    """protobufjs reads the Timestamp from the schema's own google/protobuf/timestamp.proto; a time that
    is not the log time is refused."""
    _StampedLog(tmp_path / "stamped.mcap")
    result = _Check(tmp_path / "stamped.mcap")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == {"/stamped": 5}
    _StampedLog(tmp_path / "off.mcap", shift_ns=1)
    result = _Check(tmp_path / "off.mcap")
    assert result.returncode == 1
    assert result.stderr.startswith("foxglove check: /stamped at 0 ns: timestamp {")
    assert "is not the log time" in result.stderr
