"""The 3D scene of a run, for Foxglove's 3D panel: /tf, /scene, /scene/static, /robot_description.

:class:`SceneLogger` is a publishing sink beside :class:`~sm_drake.log.mcap_log.McapLogger`:

- ``/tf`` (``foxglove.FrameTransforms``), every 10 ms: the robot's kinematic
  chain (world to its base, each body to the next, as its joints chain them),
  and the body to each named frame (``nozzle``, ``tcp``);
- ``/scene/static`` (``foxglove.SceneUpdate``), at t = 0: the robot, drawn
  from the model's own illustration geometry and locked to the bodies'
  frames, the original path, the PCA's planes and the RRS's planes
  (translucent squares);
- ``/scene`` (``foxglove.SceneUpdate``), every 100 ms and when the gun
  switches: the whole changing scene, the modified path p*_ref so far and
  the spray cone at the nozzle while the gun is on (tracking error below the
  threshold, Section 7.1.1);
- ``/robot_description``: the robot's URDF at t = 0 (when its model is one),
  for Foxglove's URDF layer, which draws the model's own meshes on /tf.

Every topic's latest message draws all it should, so the 3D panel is whole
after a seek and for a live client joining late (docs/log.md).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from xml.etree import ElementTree

import foxglove
import numpy as np
import orjson
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    CylinderPrimitive,
    FrameTransforms,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    Timestamp,
    Vector3,
)
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.blocks.path_source import MakePath
from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
from sm_drake.log.foxglove_entities import (
    FOREVER,
    MODIFIED_PATH_COLOR,
    PATH_COLOR,
    SPRAY_COLOR,
    ConstraintPlaneEntities,
    Line,
    RobotEntities,
    Stamp,
    TransformOf,
)
from sm_drake.paths import PathCentre, PathSamples
from sm_drake.robot.models import ModelError, resolve
from sm_drake.scenario import JointSpeedLimits

TF_PERIOD_S = 0.01  # 100 Hz
PATH_PERIOD_S = 0.1  # /scene (the modified path so far) every 100 ms
STATIC_RESEND_S = 1.0  # /scene/static and /robot_description to the live view every second
MAX_TRAIL_POINTS = 2000  # the modified path's points in one /scene message, at most
STATIC_TOPIC = "/scene/static"
LIVE_TWIN = {"sent_every_s": str(STATIC_RESEND_S)}  # the live view's channel of a static topic
DESCRIPTION_TOPIC = "/robot_description"
# ROS's std_msgs/String as JSON: what Foxglove's URDF layer reads on /robot_description (its `data`).
DESCRIPTION_SCHEMA = {
    "title": "std_msgs/String",
    "type": "object",
    "properties": {"data": {"type": "string", "description": "the robot's URDF"}},
}


class SceneLogger(LeafSystem):
    """Publishes /tf, /scene, /scene/static and /robot_description for Foxglove's 3D panel.

    Args:
        context: the foxglove context the MCAP writer records.
        plant, scene_graph, instance: the simulated robot (finalized).
        named_frames: frames of the robot to publish beside its bodies (nozzle, tcp).
        nozzle_frame: where the spray cone is drawn (its z axis points to the target).
        stand_off: length of the drawn spray cone, m.
        path_points: (N, 3) points of the original path.
        static_entities: more entities that never change (the constraint planes).
        robot_description: the robot's URDF text, for Foxglove's URDF layer (None: no such channel).
        sink: the log's :class:`~sm_drake.log.mcap_log.McapLogger`: the messages go through it, so the
            file is in time order, and the live view gets the static topics again every second.

    Its input ``gun_on`` is the spray gun block's ``on``, ``p_ref_star`` the PCA's. With ``scheme``
    False (a robot replaying a plan) they are not declared: the robot, its path and the planes only.

    What Foxglove restores after a seek is the latest message of each topic before the new time, and
    what a live client joining late gets is the next message of each: so each topic's message is
    whole. ``/scene/static`` (the robot's bodies, the planes, the original path) and
    ``/robot_description`` are written once, at t = 0, and sent to the live view every
    ``STATIC_RESEND_S`` on channels of their own that the file does not record (the ids in the
    sink's ``live_only``, and the file's in its ``file_only``); ``/scene`` is the whole changing scene
    (the modified path so far, the spray cone) every ``PATH_PERIOD_S`` and when the gun switches.
    """

    def __init__(
        self,
        context: foxglove.Context,
        plant,
        scene_graph,
        instance,
        *,
        named_frames: Sequence[str],
        nozzle_frame: str,
        stand_off: float,
        path_points: np.ndarray,
        static_entities: Sequence[SceneEntity],
        scheme: bool = True,
        robot_description: str | None = None,
        sink=None,
    ):
        super().__init__()
        self._scheme = scheme
        self._sink = sink
        self._edges = _ChainEdges(plant, instance)
        self._named = []
        for name in named_frames:
            frame = plant.GetFrameByName(name, instance)
            self._named.append((name, frame.body().name(), frame.GetFixedPoseInBodyFrame()))
        self._nozzle = nozzle_frame
        self._stand_off = float(stand_off)
        self._tf = FrameTransformsChannel("/tf", context=context)
        self._scene = SceneUpdateChannel("/scene", context=context)
        static = [*RobotEntities(plant, scene_graph, instance), *static_entities]
        static.append(
            SceneEntity(
                lifetime=FOREVER,
                timestamp=Stamp(0.0),
                frame_id="world",
                id="path/original",
                lines=[Line(path_points, PATH_COLOR)],
            )
        )
        self._static = SceneUpdate(entities=static)
        # (the channel the file records, its live view's twin or None, the message): the topics written
        # once, each with a channel per sink (the twin's metadata makes it a channel of its own)
        static_topics = [(lambda **kw: SceneUpdateChannel(STATIC_TOPIC, context=context, **kw), self._static)]
        if robot_description is not None:
            description = orjson.dumps({"data": robot_description})
            static_topics.append((lambda **kw: _DescriptionChannel(context, **kw), description))
        self._statics = [
            (make(), _Twin(make) if sink is not None else None, message) for make, message in static_topics
        ]
        if sink is not None:  # each of these topics once in the file, again and again live
            sink.file_only |= {file.id() for file, _, _ in self._statics}
            sink.live_only |= {live.id() for _, live, _ in self._statics}
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        if scheme:
            self._p_ref_star = self.DeclareVectorInputPort("p_ref_star", 3)
            self._gun_on_port = self.DeclareVectorInputPort("gun_on", 1)
        self._trail: list[np.ndarray] = []
        self._gun_on = False
        self.DeclareInitializationPublishEvent(self._PublishStatic)
        # One event: a second one at 0.1 s would fire at k * 0.1 s, times that are not all the
        # ticks' own (3 * 0.1 > 600 * 0.0005), and each would add a step to the plant's integration.
        self._tf_per_scene = round(PATH_PERIOD_S / TF_PERIOD_S)
        self._tf_per_resend = round(STATIC_RESEND_S / TF_PERIOD_S)
        self._tf_count = 0
        self.DeclarePeriodicPublishEvent(TF_PERIOD_S, 0.0, self._Publish)

    def _Log(self, channel, message, log_time: int) -> None:
        if self._sink is None:
            channel.log(message, log_time=log_time)
        else:
            self._sink.Later(log_time, lambda: channel.log(message, log_time=log_time))

    def _Publish(self, context):
        scheme = self._scheme
        p_ref_star = self._p_ref_star.Eval(context) if scheme else None
        on = bool(self._gun_on_port.Eval(context)[0] > 0.5) if scheme else False
        self.Publish(context.get_time(), self._poses.Eval(context), p_ref_star, on)

    def Publish(self, t: float, poses, p_ref_star, gun_on: bool) -> None:
        """What the periodic event publishes at time ``t`` s from the bodies' ``poses`` (by BodyIndex),
        the PCA's ``p_ref_star`` and the gun's state (both unused without the scheme): for a run
        computed without the Simulator (:mod:`sm_drake.run.main_loop`)."""
        self._tf_count += 1
        log_time = round(t * 1e9)
        changed = self._PublishTf(t, poses, p_ref_star, gun_on)
        if changed or (self._tf_count % self._tf_per_scene == 1 and self._tf_count > 1):
            self._PublishScene(log_time)
        if self._tf_count % self._tf_per_resend == 1 and self._tf_count > 1:
            for _, live, message in self._statics:
                if live is not None:
                    self._Log(live, message, log_time)

    def _PublishStatic(self, context):
        self.PublishStatic(context.get_time())

    def PublishStatic(self, t: float) -> None:
        """The topics written once (the robot's bodies, the planes, the path; the URDF), at ``t`` s."""
        log_time = round(t * 1e9)
        for file, live, message in self._statics:
            self._Log(file, message, log_time)
            if live is not None:
                self._Log(live, message, log_time)

    def _PublishTf(self, t: float, poses, p_ref_star, on: bool) -> bool:
        """Logs /tf; returns whether the gun switched (the scene to write again now)."""
        stamp, log_time = Stamp(t), round(t * 1e9)
        transforms = []
        for parent, child, parent_index, index in self._edges:
            X = poses[index] if parent_index is None else poses[parent_index].InvertAndCompose(poses[index])
            transforms.append(TransformOf(stamp, parent, child, X))
        transforms += [TransformOf(stamp, body, name, X_BF) for name, body, X_BF in self._named]
        self._Log(self._tf, FrameTransforms(transforms=transforms), log_time)
        if not self._scheme:  # a robot without the scheme (a replay): no modified path, no spray
            return False
        self._trail.append(np.array(p_ref_star, dtype=float))
        if len(self._trail) > MAX_TRAIL_POINTS:  # a long run: every other point of the older half
            half = len(self._trail) // 2
            self._trail = self._trail[:half:2] + self._trail[half:]
        if on != self._gun_on:
            self._gun_on = on
            return True
        return False

    def _PublishScene(self, log_time: int) -> None:
        """The whole changing scene: the modified path so far, the spray cone if the gun is on."""
        stamp = Stamp(log_time / 1e9)
        entities = []
        if len(self._trail) >= 2:
            entities.append(
                SceneEntity(
                    lifetime=FOREVER,
                    timestamp=stamp,
                    frame_id="world",
                    id="path/modified",
                    lines=[Line(np.array(self._trail), MODIFIED_PATH_COLOR)],
                )
            )
        deletions = []
        if self._gun_on:
            entities.append(self._Spray(stamp))
        else:
            deletions.append(
                SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id="spray")
            )
        self._Log(self._scene, SceneUpdate(deletions=deletions, entities=entities), log_time)

    def _Spray(self, stamp: Timestamp) -> SceneEntity:
        length = self._stand_off
        cone = CylinderPrimitive(
            pose=Pose(position=Vector3(z=length / 2), orientation=Quaternion(w=1.0)),
            size=Vector3(x=0.6 * length, y=0.6 * length, z=length),
            bottom_scale=0.0,
            top_scale=1.0,
            color=SPRAY_COLOR,
        )
        return SceneEntity(
            timestamp=stamp,
            frame_id=self._nozzle,
            id="spray",
            lifetime=FOREVER,
            frame_locked=True,
            cylinders=[cone],
        )


def _ChainEdges(plant, instance) -> list[tuple[str, str, int | None, int]]:
    """The /tf tree of the robot's bodies, as its joints chain them (the URDF's own tree, so
    Foxglove's URDF layer and the frames agree): (parent frame, body, the parent body's index or
    None for the world, the body's index). A body whose parent is not the robot's (the world, a
    pedestal of the user's plant) hangs from ``world`` at its pose in the world."""
    bodies = {int(i) for i in plant.GetBodyIndices(instance)}
    parent_of = {}
    for index in plant.GetJointIndices():  # every model's: a robot may hang on a body of the user's
        joint = plant.get_joint(index)
        parent_of[int(joint.child_body().index())] = joint.parent_body()
    edges = []
    for index in sorted(bodies):
        body = plant.get_body(BodyIndex(index))
        parent = parent_of.get(index)
        if parent is not None and int(parent.index()) in bodies:
            edges.append((parent.name(), body.name(), int(parent.index()), index))
        else:
            edges.append(("world", body.name(), None, index))
    return edges


class _TwinNotice(logging.Filter):
    """Drops the SDK's notice of a second channel on one topic (its logger ``foxglove.context``, which
    says it once a log has been opened in the process): a static topic's live twin is one by design."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "already exists in this context" not in record.getMessage()


def _Twin(make):
    """The live view's channel of a static topic (``make(metadata=LIVE_TWIN)``), its SDK notice left out."""
    sdk_log, notice = logging.getLogger("foxglove.context"), _TwinNotice()
    sdk_log.addFilter(notice)
    try:
        return make(metadata=LIVE_TWIN)
    finally:
        sdk_log.removeFilter(notice)


def _DescriptionChannel(
    context: foxglove.Context, metadata: dict[str, str] | None = None
) -> foxglove.Channel:
    return foxglove.Channel(DESCRIPTION_TOPIC, schema=DESCRIPTION_SCHEMA, context=context, metadata=metadata)


def RobotDescription(scenario, plant, instance) -> str | None:
    """The robot's URDF, if its model is a URDF file (Foxglove's URDF layer reads no other).

    A revolute or prismatic joint's ``<limit>`` without ``velocity`` (the shipped models leave it to
    the scenario) gets the speed this run holds the joint to, ``limits.qdot_max``: the URDF
    specification requires it, and so does Foxglove's reader, which refuses the whole file otherwise.
    """
    try:
        path = resolve(scenario.robot.model, scenario.robot.packages)
    except ModelError:
        return None
    if path.suffix.lower() != ".urdf":
        return None
    text = path.read_text(errors="replace")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError:
        return text  # Drake read it: as it is
    for prefix, uri in re.findall(r'xmlns:([A-Za-z_][\w.-]*)="([^"]*)"', text):
        ElementTree.register_namespace(prefix, uri)  # written back with the file's own prefixes
    qdot_max = JointSpeedLimits(scenario.limits, plant.num_velocities(instance))
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    offset = min((j.velocity_start() for j in joints if j.num_velocities()), default=0)  # the robot's first
    edited = False
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        name = joint.get("name", "")
        if limit is None or "velocity" in limit.attrib or not plant.HasJointNamed(name, instance):
            continue
        drake_joint = plant.GetJointByName(name, instance)
        if drake_joint.num_velocities() != 1:
            continue
        limit.set("velocity", repr(float(qdot_max[drake_joint.velocity_start() - offset])))
        edited = True
    return ElementTree.tostring(root, encoding="unicode") if edited else text


def _SceneLogger(
    context, scenario, plant, scene_graph, robot, path, pca, rrs, *, path_centre, sink, scheme=True
) -> SceneLogger:
    nozzle, tcp = scenario.spray_gun.nozzle_frame, scenario.robot.tcp_frame
    stand_off = _Distance(plant, plant.GetFrameByName(nozzle, robot), plant.GetFrameByName(tcp, robot))
    planes = ConstraintPlaneEntities(pca, rrs, path_centre=path_centre, robot_origin=np.zeros(3))
    return SceneLogger(
        context,
        plant,
        scene_graph,
        robot,
        named_frames=[nozzle, tcp],
        nozzle_frame=nozzle,
        stand_off=stand_off,
        path_points=path,
        static_entities=planes,
        scheme=scheme,
        robot_description=RobotDescription(scenario, plant, robot),
        sink=sink,
    )


def AddSceneLogger(
    builder, handles, context: foxglove.Context, *, sink=None, name: str = "scene_log"
) -> SceneLogger:
    """Adds the 3D scene's publisher of a tracking diagram (``handles`` from
    :func:`sm_drake.diagram.AddTrackingControl`), for Foxglove's 3D panel (docs/log.md), named ``name``.

    ``sink``: the log's :class:`~sm_drake.log.mcap_log.McapLogger` (:func:`AddTrackingLog` gives it),
    which writes the scene's messages in time order with its own."""
    source = handles.path_source
    _, points = PathSamples(source.path, source.lambda_start, source.lambda_end)
    scene = builder.AddNamedSystem(
        name,
        _SceneLogger(
            context,
            handles.scenario,
            handles.plant,
            handles.scene_graph,
            handles.robot,
            points,
            handles.path_conditioning.constraints,
            handles.redundancy_resolution.constraints,
            path_centre=PathCentre(source.path, points),
            sink=sink,
        ),
    )
    builder.Connect(handles.loop.body_poses_port(), scene.GetInputPort("body_poses"))
    builder.Connect(handles.path_conditioning.GetOutputPort("p_ref_star"), scene.GetInputPort("p_ref_star"))
    builder.Connect(handles.spray_gun.GetOutputPort("on"), scene.GetInputPort("gun_on"))
    return scene


def AddReplaySceneLogger(
    builder, scenario, plant, scene_graph, robot, context: foxglove.Context, *, path: np.ndarray, sink=None
) -> SceneLogger:
    """Adds the 3D scene of a robot replaying a plan with no scheme in the loop (open loop): the
    robot, ``path`` (the plan's tcp, (N, 3)) and the scenario's constraint planes; ``sink`` as
    :func:`AddSceneLogger`'s."""
    pca = WorkspaceConstraints(scenario.path_conditioning)
    rrs = ConfigurationConstraints(scenario.redundancy_resolution)
    centre = PathCentre(MakePath(scenario.path), path)
    logger = _SceneLogger(
        context,
        scenario,
        plant,
        scene_graph,
        robot,
        path,
        pca,
        rrs,
        path_centre=centre,
        sink=sink,
        scheme=False,
    )
    scene = builder.AddNamedSystem("scene_log", logger)
    builder.Connect(plant.get_body_poses_output_port(), scene.GetInputPort("body_poses"))
    return scene


def _Distance(plant, frame_A, frame_B) -> float:
    """The distance between two frames: from their fixed poses when one body holds both (the same in
    every configuration), else at the plant's default configuration."""
    if frame_A.body().index() == frame_B.body().index():
        X_AB = frame_A.GetFixedPoseInBodyFrame().inverse() @ frame_B.GetFixedPoseInBodyFrame()
    else:
        X_AB = plant.CalcRelativeTransform(plant.CreateDefaultContext(), frame_A, frame_B)
    return float(np.linalg.norm(X_AB.translation()))
