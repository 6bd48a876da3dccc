"""The MCAP log, read back with the mcap library: every channel, every tick, the same values."""

from __future__ import annotations

import itertools
import json
import logging
import re

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from pydrake.common.yaml import yaml_load_typed

from sm_drake.diagram import BLOCKS
from sm_drake.load import LoadScenario
from sm_drake.log.mcap_reader import ReadSignalLog
from sm_drake.run.simulate import simulate
from sm_drake.scenario import Scenario

SCENE_TOPICS = ("/tf", "/scene", "/scene/static", "/robot_description")  # for Foxglove's 3D panel
SCENES = ("/scene/static", "/scene")


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "short.mcap"
    result = simulate(LoadScenario(overrides=["simulation.duration_max=0.5"]), log_path=path)
    return result, path


SIGNALS = [f"/{name}" for name in BLOCKS if name != "kinematic_robot"] + ["/robot"]


def _messages(path, topics=None):
    """topic -> (log time, message decoded by the protobuf runtime, schema, channel) per message."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            out.setdefault(channel.topic, []).append((message.log_time, decoded, schema, channel))
    return out


def _decoded(path, topic):
    """(log time, decoded message) of one topic."""
    return [(log_time, decoded) for log_time, decoded, _, _ in _messages(path, [topic]).get(topic, [])]


def test_every_channel_has_its_schema_and_one_message_per_tick(logged_run):
    result, path = logged_run
    messages = {topic: rows for topic, rows in _messages(path, SIGNALS).items()}
    online = [name for name in BLOCKS if name != "kinematic_robot"]  # offline's stand-in for the plant
    assert set(messages) == {f"/{name}" for name in (*online, "robot")}
    ticks = len(result.t)
    assert ticks == 1001
    layouts = {**{name: block.signal_layout for name, block in result.handles.blocks().items()}}
    for topic, rows in messages.items():
        assert len(rows) == ticks, topic
        times = np.array([t for t, _, _, _ in rows])
        np.testing.assert_array_equal(times, np.round(result.t * 1e9).astype(int))
        schema, channel = rows[0][2], rows[0][3]
        assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
        assert schema.name == f"sm_drake.{topic[1:]}"
        fields = [field.name for field in rows[0][1].DESCRIPTOR.fields]
        if topic[1:] in layouts:
            layout = layouts[topic[1:]]
            assert fields == [*layout.names, "timestamp"]
            assert json.loads(channel.metadata["units"]) == layout.units
        else:
            assert fields == ["q", "qdot", "timestamp"]


def test_values_read_back_equal_the_simulation_signals(logged_run):
    """Decoded one message at a time by the protobuf runtime, and by ReadSignalLog's batch decoder:
    the doubles of the run, bit for bit."""
    result, path = logged_run
    messages = _messages(path, SIGNALS)
    log = ReadSignalLog(path)
    for block, signals in result.signals.items():
        rows = [m for _, m, _, _ in messages[f"/{block}"]]
        for name, values in signals.items():
            logged = np.array([getattr(row, name) for row in rows], dtype=float).reshape(values.shape)
            np.testing.assert_array_equal(logged, values, err_msg=f"{block}.{name}")
            assert log.channels[f"/{block}"][name].tobytes() == values.tobytes(), f"{block}.{name}"
    robot = [m for _, m, _, _ in messages["/robot"]]
    np.testing.assert_array_equal(np.array([list(r.q) for r in robot]), result.q)
    np.testing.assert_array_equal(log.channels["/robot"]["qdot"], result.qdot)


def test_a_flat_message_of_another_writer_is_read_by_the_protobuf_runtime(tmp_path):
    """A proto3 writer omits a scalar that is 0, so its messages differ in length and the batch decoder
    declines them: they are decoded one by one by the protobuf runtime, to the same values."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.writer import Writer

    file = descriptor_pb2.FileDescriptorProto(name="other.proto", package="sm_drake", syntax="proto3")
    message = file.message_type.add(name="other")
    for number, (name, label) in enumerate([("b", 3), ("a", 1)], start=1):
        message.field.add(
            name=name, number=number, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE, label=label
        )
    schema = descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    other = message_factory.GetMessageClass(pool.FindMessageTypeByName("sm_drake.other"))
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        channel = writer.register_channel(
            "/other", "protobuf", writer.register_schema("sm_drake.other", "protobuf", schema)
        )
        for i in range(3):
            writer.add_message(channel, i, other(a=float(i), b=[1.5] * 2).SerializeToString(), i)
        writer.finish()
    log = ReadSignalLog(path)
    np.testing.assert_array_equal(log.channels["/other"]["a"], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(log.channels["/other"]["b"], [[1.5, 1.5]] * 3)


def test_metadata_explains_the_log(logged_run):
    result, path = logged_run
    with open(path, "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    constraints = metadata["constraints"]
    names = constraints["redundancy_resolution"].split(",")
    assert names == list(result.constraint_names["redundancy_resolution"])
    assert len(names) == result.signals["redundancy_resolution"]["sigma"].shape[1]
    assert constraints["path_conditioning"].split(",") == ["a", "b", "c", "d"]
    # The scenario record reloads to the very scenario that ran.
    reloaded = yaml_load_typed(schema=Scenario, data=metadata["scenario"]["yaml"], defaults=Scenario())
    assert reloaded == result.scenario
    assert metadata["scenario"]["version.drake"].startswith("1.")


def test_tf_at_100_hz_follows_the_kinematic_chain_to_the_tool_frames(logged_run):
    result, path = logged_run
    tf = _decoded(path, "/tf")
    assert len(tf) == 51  # 0.5 s at 100 Hz, t = 0 included
    edges = {(t.parent_frame_id, t.child_frame_id) for t in tf[0][1].transforms}
    chain = ["world", "base", "link1", "link2", "link3", "link4", "link5", "link6"]
    assert edges == {*itertools.pairwise(chain), ("link6", "nozzle"), ("link6", "tcp")}
    # Chained to the world, link6 and the tcp at the last message are where the plant puts them.
    plant = result.handles.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, result.q[-1])
    positions = _WorldPositions(tf[-1][1])
    for frame in ("link6", "tcp"):
        p = plant.GetFrameByName(frame).CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(positions[frame], p, atol=1e-12)


def _WorldPositions(message) -> dict[str, np.ndarray]:
    """Each child frame of one FrameTransforms message in the world, by composing up the tree."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform

    parent = {}
    for t in message.transforms:
        q = Quaternion(w=t.rotation.w, x=t.rotation.x, y=t.rotation.y, z=t.rotation.z)
        X = RigidTransform(q, [t.translation.x, t.translation.y, t.translation.z])
        parent[t.child_frame_id] = (t.parent_frame_id, X)

    def world(frame):
        if frame == "world":
            return RigidTransform()
        up, X = parent[frame]
        return world(up) @ X

    return {frame: world(frame).translation() for frame in parent}


def test_the_static_scene_draws_the_robot_the_planes_and_the_path_once(logged_run):
    _, path = logged_run
    static = _decoded(path, "/scene/static")
    assert len(static) == 1 and static[0][0] == 0  # once, at t = 0: a seek restores it (docs/log.md)
    first = {e.id: e for e in static[0][1].entities}
    for body in ("base", "link1", "link2", "link3", "link4", "link5", "link6"):
        entity = first[f"robot/{body}"]
        assert entity.frame_id == body and entity.frame_locked
        assert len(entity.cylinders) + len(entity.cubes) + len(entity.spheres) > 0
    assert len(first["robot/link6"].cylinders) >= 4  # shaft, flange, gun body, nozzle
    assert len(first["planes/pca/0"].cubes) == 4 and len(first["planes/rrs/0"].cubes) == 2
    assert len(first["path/original"].lines[0].points) == 600


def test_each_scene_message_is_the_whole_changing_scene_and_the_spray_only_when_on(logged_run):
    result, path = logged_run
    scene = _decoded(path, "/scene")
    periodic = [(t, u) for t, u in scene if t % 100_000_000 == 0]
    assert [t for t, _ in periodic] == [k * 100_000_000 for k in range(1, 6)]  # every 0.1 s
    p_ref_star = result.signals["path_conditioning"]["p_ref_star"]
    for t, update in periodic:
        (line,) = next(e for e in update.entities if e.id == "path/modified").lines
        # The modified path from t = 0 to this message, a point every 10 ms.
        expected = p_ref_star[np.searchsorted(result.t, np.arange(0, t / 1e9 + 1e-9, 0.01) - 1e-9)]
        points = np.array([[q.x, q.y, q.z] for q in line.points])
        np.testing.assert_array_equal(points, expected)
    # The gun is off at the start (122 mm error) and turns on once |e_p| < 10 mm: every message says
    # which, the cone while on, its deletion while off.
    on = [(t, any(e.id == "spray" for e in u.entities)) for t, u in scene]
    for _, update in scene:
        assert any(e.id == "spray" for e in update.entities) != any(d.id == "spray" for d in update.deletions)
    t_on = next(t for t, is_on in on if is_on) / 1e9
    assert on[0][1] is False
    e = np.linalg.norm(result.signals["kinematic_controller"]["e_p"], axis=1)
    assert e[result.t < t_on - 0.01].min() >= 0.01 - 1e-9
    assert e[np.searchsorted(result.t, t_on)] < 0.01


def test_the_robot_description_is_the_models_urdf_with_the_runs_speeds(logged_run):
    """Foxglove's URDF reader (as the URDF specification) requires a limit's velocity; the PUMA's file
    leaves it to the scenario, so the logged URDF carries limits.qdot_max. Else it is the file's."""
    from xml.etree import ElementTree

    from sm_drake.robot.models import resolve

    result, path = logged_run
    ((t, message),) = [(m.log_time, m.data) for m in _Raw(path, "/robot_description")]
    assert t == 0
    logged = ElementTree.fromstring(json.loads(message)["data"])
    model = ElementTree.parse(resolve(result.scenario.robot.model))
    assert [j.get("name") for j in logged.iter("joint")] == [j.get("name") for j in model.iter("joint")]
    limits = {j.get("name"): j.find("limit") for j in logged.iter("joint") if j.find("limit") is not None}
    assert len(limits) == 6
    speeds = result.scenario.limits.qdot_max
    for k, limit in enumerate(limits.values()):
        assert float(limit.get("velocity")) == (speeds[k] if len(speeds) > 1 else speeds[0])
    original = {j.get("name"): j.find("limit") for j in model.iter("joint") if j.find("limit") is not None}
    for name, limit in limits.items():
        assert {k: v for k, v in limit.attrib.items() if k != "velocity"} == original[name].attrib


def _Raw(path, topic):
    with open(path, "rb") as f:
        return [message for _, _, message in make_reader(f).iter_messages(topics=[topic])]


def test_the_log_is_in_time_order_chunk_after_chunk(logged_run):
    """The scene's messages go through the signals' sink, which writes them between its ticks: a
    streaming reader sees every message in log-time order, and no two chunks overlap in time."""
    _, path = logged_run
    with open(path, "rb") as f:
        reader = make_reader(f)
        times = [message.log_time for _, _, message in reader.iter_messages(log_time_order=False)]
        chunks = sorted(
            (c.message_start_time, c.message_end_time) for c in reader.get_summary().chunk_indexes
        )
    assert times == sorted(times) and len(times) > 9000
    assert all(end <= start for (_, end), (start, _) in itertools.pairwise(chunks))


def test_a_logged_run_records_the_same_signals_as_an_unlogged_one(logged_run):
    """With a log, the rows come from the MCAP sink; without, from Drake's VectorLogSinks: equal."""
    result, _ = logged_run
    plain = simulate(LoadScenario(overrides=["simulation.duration_max=0.5"]))
    np.testing.assert_array_equal(plain.t, result.t)
    np.testing.assert_array_equal(plain.q, result.q)
    for block, signals in plain.signals.items():
        for name, values in signals.items():
            np.testing.assert_array_equal(result.signals[block][name], values, err_msg=f"{block}.{name}")


def test_a_channel_or_field_name_protobuf_cannot_hold_is_refused_when_the_log_is_added():
    from pydrake.systems.framework import DiagramBuilder

    from sm_drake.diagram import AddTrackingControl
    from sm_drake.log.tracking_log import AddTrackingLog

    for channels, what in [
        ({"my-filter": (None, ["a", "b", "c"])}, "channel name 'my-filter' is not an identifier"),
        ({"mine": (None, ["a", "b", "3c"])}, "field name of channel 'mine': '3c' is not an identifier"),
        ({"mine": (None, ["a", "b", "timestamp"])}, "'timestamp' is the message's time"),
    ]:
        builder = DiagramBuilder()
        handles = AddTrackingControl(builder, LoadScenario())
        port = handles.kinematic_controller.GetOutputPort("p_dot")
        channels = {name: (port, fields) for name, (_, fields) in channels.items()}
        with pytest.raises(ValueError, match=re.escape(what)):
            AddTrackingLog(builder, handles, channels=channels)


def test_every_scene_entity_has_a_lifetime_and_every_line_a_pose(logged_run):
    """foxglove.SceneUpdate's JSON schema requires them; protobuf leaves an unset message out, so the
    log sets them (a lifetime of 0: until deleted; the identity pose)."""
    from google.protobuf.json_format import MessageToDict

    _, path = logged_run
    lines = 0
    for _, update in _decoded(path, "/scene") + _decoded(path, "/scene/static"):
        message = MessageToDict(
            update, preserving_proto_field_name=True, always_print_fields_with_no_presence=True
        )
        for entity in message["entities"]:
            assert "lifetime" in entity, entity["id"]  # a google.protobuf.Duration: "0s" in JSON
            for line in entity["lines"]:
                assert set(line["pose"]) == {"position", "orientation"}, entity["id"]
                lines += 1
    assert lines >= 6  # the original path, and the modified one in each of five messages


def test_the_scene_entities_are_the_ones_docs_log_md_names(logged_run):
    """docs/log.md's paragraphs on /scene/static and /scene name each entity id (<...> a part that
    varies): every entity of the log is one of them, and each of them is in the log."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "log.md").read_text()
    paragraphs = [text[text.index(f"`{topic}` holds") :].split("\n\n")[0] for topic in SCENES]
    named = sorted(set(re.findall(r"`((?:robot|path|planes)/[\w/<>]+|spray)`", "\n".join(paragraphs))))
    patterns = {name: re.compile(re.sub(r"<\w+>", r"[^/]+", name) + r"\Z") for name in named}
    _, path = logged_run
    updates = [update for topic in SCENES for _, update in _decoded(path, topic)]
    ids = {e.id for update in updates for e in update.entities}
    ids |= {d.id for update in updates for d in update.deletions if d.id}
    unnamed = sorted(i for i in ids if not any(p.match(i) for p in patterns.values()))
    assert not unnamed, f"entities docs/log.md does not name: {unnamed}"
    absent = sorted(name for name, p in patterns.items() if not any(p.match(i) for i in ids))
    assert not absent, f"docs/log.md names entities the log does not have: {absent}"
    assert len(named) >= 6


def test_a_robot_described_with_meshes_is_drawn_with_its_mesh_files(tmp_path):
    """Most real robots are meshes: each becomes a ModelPrimitive holding the file (the log stays
    self-contained), at its pose and scale; a colour the model gives overrides the mesh's own."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from sm_drake.log.foxglove_entities import RobotEntities

    cube = tmp_path / "cube.obj"
    corners = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    faces = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    cube.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners)
        + "".join(f"f {a} {b} {c} {d}\n" for a, b, c, d in faces)
    )
    model = f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="meshed">
  <link name="arm">
    <inertial><mass>1</mass></inertial>
    <visual name="shell"><pose>0.1 0 0.2 0 0 0</pose>
      <geometry><mesh><uri>file://{cube}</uri><scale>0.5 0.5 2</scale></mesh></geometry>
      <material><diffuse>0.9 0.1 0.1 1</diffuse></material>
    </visual>
  </link>
</model></sdf>"""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    (instance,) = Parser(plant).AddModelsFromString(model, "sdf")
    plant.Finalize()
    # Read back as Foxglove reads it: the SceneUpdate's protobuf, decoded from its own schema.
    from foxglove.messages import SceneUpdate
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = SceneUpdate.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    update = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    encoded = SceneUpdate(entities=RobotEntities(plant, scene_graph, instance)).encode()
    (entity,) = update.FromString(encoded).entities
    assert entity.id == "robot/arm" and entity.frame_locked
    (mesh,) = entity.models
    assert mesh.media_type == "model/obj" and mesh.data == cube.read_bytes()
    assert (mesh.scale.x, mesh.scale.y, mesh.scale.z) == (0.5, 0.5, 2.0)
    assert (mesh.pose.position.x, mesh.pose.position.z) == pytest.approx((0.1, 0.2))
    assert mesh.override_color and mesh.color.r == pytest.approx(0.9)


def test_a_channel_of_other_messages_is_left_out_of_the_signals(tmp_path):
    """A protobuf channel that is not numbers (a text field here) beside the signals: read past, not
    an error that would keep sm-drake figures from the log."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.writer import Writer

    file = descriptor_pb2.FileDescriptorProto(name="note.proto", package="mine", syntax="proto3")
    message = file.message_type.add(name="note")
    message.field.add(name="text", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_STRING, label=1)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    note = message_factory.GetMessageClass(pool.FindMessageTypeByName("mine.note"))
    path = tmp_path / "notes.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        schema = descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()
        channel = writer.register_channel(
            "/notes", "protobuf", writer.register_schema("mine.note", "protobuf", schema)
        )
        writer.add_message(channel, 0, note(text="hello").SerializeToString(), 0)
        writer.finish()
    log = ReadSignalLog(path)
    assert "/notes" not in log.channels and "/notes" not in log.times


# The field `timestamp` (a google.protobuf.Timestamp, after the layout's fields): every message's log time.
STAMP_LAYOUT = [("a", None, "m"), ("v", 3, "m/s"), ("none", 0), ("flag", None)]
# 0 (an empty Timestamp), under a second, whole seconds, both parts, the largest nanos, near 2**63 ns.
STAMP_TIMES = [0, 500_000, 1_000_000_000, 1_500_000_000, 127_999_999_999, 128 * 10**9 + 2**28, 2**63 - 1]


def _StampedRows():
    from sm_drake.blocks.signals import SignalLayout

    layout = SignalLayout(STAMP_LAYOUT)
    rows = np.random.default_rng(7).normal(size=(len(STAMP_TIMES), layout.size))
    rows[1, 0] = 0.0  # a 0 scalar, written (the batch encoder writes every value)
    rows[2, 1:4] = [np.inf, -np.inf, np.nan]
    return layout, rows, np.array(STAMP_TIMES, dtype=np.int64)


def _MessageClass(schema_name: str, schema: bytes):
    """The message class of a channel's schema, as any protobuf reader makes it: from its own files."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def test_every_message_carries_its_log_time_as_a_protobuf_timestamp():
    """Decoded by the protobuf runtime from the schema alone (google/protobuf/timestamp.proto is in the
    set, as Foxglove needs): the values bit for bit, `timestamp` the log time; the bytes are the ones
    protobuf itself writes for that message; RowCodec.Decode reads the values and the times back."""
    from google.protobuf import descriptor_pb2

    from sm_drake.log.protobuf_rows import RowCodec

    layout, rows, times = _StampedRows()
    codec = RowCodec("stamped", layout)
    files = descriptor_pb2.FileDescriptorSet.FromString(codec.schema).file
    assert [f.name for f in files] == ["google/protobuf/timestamp.proto", "sm_drake/stamped.proto"]
    assert list(files[1].dependency) == ["google/protobuf/timestamp.proto"]
    message = _MessageClass(codec.name, codec.schema)
    assert [f.name for f in message.DESCRIPTOR.fields] == ["a", "v", "none", "flag", "timestamp"]
    stamp_type = message.DESCRIPTOR.fields_by_name["timestamp"].message_type
    assert stamp_type.full_name == "google.protobuf.Timestamp"
    encoded = codec.Encode(rows, times)
    for data, row, t in zip(encoded, rows, times.tolist(), strict=True):
        decoded = message.FromString(data)
        assert decoded.HasField("timestamp")
        assert decoded.timestamp.seconds * 10**9 + decoded.timestamp.nanos == t
        assert decoded.timestamp.ToNanoseconds() == t
        values = np.array([decoded.a, *decoded.v, decoded.flag])
        assert values.tobytes() == np.concatenate([row[:4], row[4:]]).tobytes()
        stamp = decoded.timestamp.SerializeToString()
        assert data.endswith(bytes([len(layout.names) + 1 << 3 | 2, len(stamp)]) + stamp)  # protobuf's bytes
        if row[0] != 0:  # proto3 leaves a 0 out; the batch encoder writes it
            assert decoded.SerializeToString() == data
    columns, decoded_times = codec.Decode(encoded, with_times=True)
    np.testing.assert_array_equal(decoded_times, times)
    assert set(columns) == set(layout.names)  # the time is not a signal
    assert columns["v"].tobytes() == rows[:, 1:4].tobytes() and columns["none"].shape == (len(times), 0)
    np.testing.assert_array_equal(codec.Decode(encoded)["flag"], rows[:, 4])
    assert codec.Encode(rows[:0], times[:0]) == []  # an empty batch


def _WriteLog(path, codecs: dict, rows, times, *, stamped: bool):
    """An MCAP log of ``codecs``' channels written as McapLogger writes one, through foxglove-sdk."""
    import foxglove

    context = foxglove.Context()
    writer = foxglove.open_mcap(path, context=context)
    for name, codec in codecs.items():
        schema = foxglove.Schema(name=codec.name, encoding="protobuf", data=codec.schema)
        channel = foxglove.Channel(f"/{name}", schema=schema, message_encoding="protobuf", context=context)
        for message, t in zip(codec.Encode(rows, times if stamped else None), times.tolist(), strict=True):
            channel.log(message, log_time=t)
    writer.close()


def test_a_log_of_stamped_messages_reads_back_the_same_signals_and_its_times(tmp_path):
    """ReadSignalLog's fields are the layout's (no `timestamp`), the values bit for bit; mcap's protobuf
    decoder, as the figures use it, gives every message its log time."""
    from sm_drake.log.protobuf_rows import RowCodec

    layout, rows, times = _StampedRows()
    path = tmp_path / "stamped.mcap"
    _WriteLog(path, {"stamped": RowCodec("stamped", layout)}, rows, times, stamped=True)
    log = ReadSignalLog(path)
    assert set(log.channels["/stamped"]) == set(layout.names)
    np.testing.assert_array_equal(log.times["/stamped"], times)
    for name in layout.names:
        assert log.channels["/stamped"][name].tobytes() == rows[:, layout.slices[name]].tobytes()
    for log_time, decoded in _decoded(path, "/stamped"):
        assert decoded.timestamp.ToNanoseconds() == log_time


def test_a_log_written_before_the_timestamp_field_still_reads(tmp_path):
    """Its schema has no `timestamp` (RowCodec(timestamp=False) writes the schema and the messages of
    before, byte for byte): ReadSignalLog reads its signals as it did, by the batch decoder."""
    from sm_drake.log.protobuf_rows import RowCodec

    layout, rows, times = _StampedRows()
    old = RowCodec("old", layout, timestamp=False)
    path = tmp_path / "old.mcap"
    _WriteLog(path, {"old": old}, rows, times, stamped=True)  # times given, none written
    assert _MessageClass(old.name, old.schema).DESCRIPTOR.fields[-1].name == "flag"
    log = ReadSignalLog(path)
    np.testing.assert_array_equal(log.times["/old"], times)
    for name in layout.names:
        assert log.channels["/old"][name].tobytes() == rows[:, layout.slices[name]].tobytes()
    reading = RowCodec.Reading(old.name, old.schema, old.Encode(rows[:1])[0])
    assert not reading.timestamp
    columns, stamps = reading.Decode(old.Encode(rows), with_times=True)
    assert stamps is None and columns["a"].tobytes() == rows[:, 0].tobytes()


def test_a_timestamp_batch_decoding_cannot_vouch_for_is_left_to_the_protobuf_runtime():
    """A Timestamp written otherwise (nanos before seconds, a stray field): Decode declines it."""
    from sm_drake.log.protobuf_rows import RowCodec

    layout, rows, times = _StampedRows()
    codec = RowCodec("stamped", layout)
    good = codec.Encode(rows[:2], times[3:5])
    body, tag = codec.Encode(rows[:1])[0], bytes([(len(layout.names) + 1) << 3 | 2])
    assert good[0] == body + tag + b"\x08\x08\x01\x10\x80\xca\xb5\xee\x01"  # 1.5 s
    for stamp in [b"\x04\x10\x05\x08\x01", b"\x04\x08\x01\x18\x05", b"\x03\x08\x01\x10"]:
        assert codec.Decode([body + tag + stamp, good[1]]) is None, stamp.hex()
    assert codec.Decode(good) is not None


def test_every_signal_message_of_a_run_has_its_log_time(logged_run):
    _, path = logged_run
    for topic, rows in _messages(path, SIGNALS).items():
        for log_time, decoded, _, _ in rows:
            assert decoded.HasField("timestamp") and decoded.timestamp.ToNanoseconds() == log_time, topic


def _ConstantLogged(path, simulators: int, end: float):
    """A diagram of one constant port logged by AddMcapLogger alone, run by ``simulators`` Simulators
    in turn to ``end``, its writer closed after them: the messages of the file (log times, values)."""
    import foxglove
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from sm_drake.log.mcap_log import AddMcapLogger

    context = foxglove.Context()
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([1.0, 2.0]))
    AddMcapLogger(builder, context, {"c": (source.get_output_port(), ["a", "b"])}, period=0.0005)
    diagram = builder.Build()
    writer = foxglove.open_mcap(path, context=context)
    sims = [Simulator(diagram) for _ in range(simulators)]
    for step in np.arange(1, 11) * end / 10:  # the Simulators advance in turns
        for sim in sims:
            sim.AdvanceTo(step)
    writer.close()
    log = ReadSignalLog(path)
    return log.times["/c"], log.channels["/c"]


def test_the_sink_alone_writes_every_tick_and_keeps_each_simulator_s_rows_apart(tmp_path):
    """Without a RunLog (a library user's diagram), the file closed after the run holds every tick,
    and two Simulators of one diagram each write their own ticks, none mixed into the other's."""
    end = 0.1255  # 252 ticks: not a whole number of batches
    times, _ = _ConstantLogged(tmp_path / "one.mcap", 1, end)
    assert len(times) == 252
    times, _ = _ConstantLogged(tmp_path / "two.mcap", 2, end)
    assert len(times) == 2 * 252
    ticks = np.round(np.asarray(times, dtype=float) / 500_000).astype(int)  # log times in ns
    assert sorted(ticks.tolist()) == sorted(2 * list(range(252)))


def test_a_second_logged_run_in_one_process_gives_no_notice_of_its_twin_channels(tmp_path, caplog):
    # Each static topic has a channel for the file and a twin for the live view (docs/log.md); the
    # SDK's notice of a second channel on one topic, which it gives once a log has been opened in the
    # process, is not the user's to read.
    scenario = LoadScenario(overrides=["simulation.duration_max=0.05", "simulation.trap_time=0"])
    with caplog.at_level(logging.INFO):
        for run in range(2):
            simulate(scenario, offline=True, log_path=tmp_path / f"{run}.mcap")
    assert [r.getMessage() for r in caplog.records if r.name.startswith("foxglove")] == []
