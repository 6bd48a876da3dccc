"""The 3D scene of a run, for Foxglove's 3D panel: /tf and /scene.

:class:`SceneLogger` is a publishing sink beside :class:`~sm_drake.log.mcap_log.McapLogger`:

- ``/tf`` (``foxglove.FrameTransforms``), every 10 ms: world to every body of
  the robot, and the body to each named frame (``nozzle``, ``tcp``);
- ``/scene`` (``foxglove.SceneUpdate``): at t = 0 the robot, drawn from the
  model's own illustration geometry and locked to the bodies' frames, the
  original path, the PCA's planes and the RRS's planes (translucent squares);
  every 100 ms the next piece of the modified path p*_ref; and the spray
  cone at the nozzle, added when the gun turns on (tracking error below the
  threshold, Section 7.1.1) and deleted when it turns off.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    ModelPrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Convex, Cylinder, Mesh, Role, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.blocks.path_source import MakePath
from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
from sm_drake.paths import PathCentre, PathSamples

TF_PERIOD_S = 0.01  # 100 Hz
PATH_PERIOD_S = 0.1  # a piece of the modified path every 100 ms
PLANE_SIDE_M = 0.8  # drawn size of a constraint plane

PATH_COLOR = Color(r=0.55, g=0.55, b=0.6, a=1.0)
MODIFIED_PATH_COLOR = Color(r=0.1, g=0.75, b=0.3, a=1.0)
CANVAS_COLOR = Color(r=0.2, g=0.45, b=0.95, a=0.25)
WALL_COLOR = Color(r=0.9, g=0.2, b=0.2, a=0.2)
SPRAY_COLOR = Color(r=1.0, g=0.55, b=0.1, a=0.35)
# Written on every entity and line, though they are protobuf's defaults: foxglove.SceneEntity's JSON
# schema requires a lifetime (0: until deleted) and LinePrimitive's a pose.
FOREVER = Duration(sec=0, nsec=0)
IDENTITY = Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _timestamp(t: float) -> Timestamp:
    nsec = round(t * 1e9)
    return Timestamp(nsec // 1_000_000_000, nsec % 1_000_000_000)


def _vector_quaternion(X: RigidTransform) -> tuple[Vector3, Quaternion]:
    p = X.translation()
    q = X.rotation().ToQuaternion()
    return Vector3(x=p[0], y=p[1], z=p[2]), Quaternion(x=q.x(), y=q.y(), z=q.z(), w=q.w())


def _pose(X: RigidTransform) -> Pose:
    position, orientation = _vector_quaternion(X)
    return Pose(position=position, orientation=orientation)


def _transform(stamp: Timestamp, parent: str, child: str, X: RigidTransform) -> FrameTransform:
    translation, rotation = _vector_quaternion(X)
    return FrameTransform(
        timestamp=stamp,
        parent_frame_id=parent,
        child_frame_id=child,
        translation=translation,
        rotation=rotation,
    )


def PlaneTransform(normal, offset: float, near) -> RigidTransform:
    """A frame on the plane n . p = d at the projection of ``near``, its z along the unit n."""
    normal, near = np.asarray(normal, dtype=float), np.asarray(near, dtype=float)
    z = normal / np.linalg.norm(normal)
    centre = near - (z @ near - offset / np.linalg.norm(normal)) * z
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return RigidTransform(RotationMatrix(np.column_stack([x, np.cross(z, x), z])), centre)


def RobotEntities(plant, scene_graph, instance, t: float = 0.0) -> list[SceneEntity]:
    """One frame-locked entity per body, drawn from its illustration geometry: cylinders, boxes and
    spheres as Foxglove's primitives, meshes as ModelPrimitives holding the mesh file."""
    inspector = scene_graph.model_inspector()
    entities = []
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        frame_id = plant.GetBodyFrameIdIfExists(index)
        if frame_id is None:
            continue
        cubes, spheres, cylinders, models = [], [], [], []
        for geometry in inspector.GetGeometries(frame_id, Role.kIllustration):
            shape = inspector.GetShape(geometry)
            pose = _pose(inspector.GetPoseInFrame(geometry))
            rgba = inspector.GetIllustrationProperties(geometry).GetPropertyOrDefault(
                "phong", "diffuse", None
            )
            color = (
                Color(r=0.7, g=0.7, b=0.7, a=1.0)
                if rgba is None
                else Color(r=rgba.r(), g=rgba.g(), b=rgba.b(), a=rgba.a())
            )
            if isinstance(shape, Cylinder):
                d = 2 * shape.radius()
                cylinders.append(
                    CylinderPrimitive(
                        pose=pose,
                        size=Vector3(x=d, y=d, z=shape.length()),
                        bottom_scale=1,
                        top_scale=1,
                        color=color,
                    )
                )
            elif isinstance(shape, Box):
                size = Vector3(x=shape.width(), y=shape.depth(), z=shape.height())
                cubes.append(CubePrimitive(pose=pose, size=size, color=color))
            elif isinstance(shape, Sphere):
                d = 2 * shape.radius()
                spheres.append(SpherePrimitive(pose=pose, size=Vector3(x=d, y=d, z=d), color=color))
            elif isinstance(shape, Mesh | Convex):
                model = _Model(shape, pose, None if rgba is None else color)
                if model is not None:
                    models.append(model)
        if cubes or spheres or cylinders or models:
            entities.append(
                SceneEntity(
                    lifetime=FOREVER,
                    timestamp=_timestamp(t),
                    frame_id=body.name(),
                    id=f"robot/{body.name()}",
                    frame_locked=True,
                    cubes=cubes,
                    spheres=spheres,
                    cylinders=cylinders,
                    models=models,
                )
            )
    return entities


# The mesh files Foxglove's 3D panel draws, by extension: their media types.
MESH_MEDIA_TYPES = {
    ".glb": "model/gltf-binary",
    ".gltf": "model/gltf+json",
    ".stl": "model/stl",
    ".obj": "model/obj",
    ".dae": "model/vnd.collada+xml",
}


def _Model(shape, pose: Pose, color: Color | None) -> ModelPrimitive | None:
    """A mesh of the model as a ModelPrimitive with the file's bytes in it (the log stays
    self-contained); None for a kind of file Foxglove does not draw. ``color`` overrides the
    mesh's own (the illustration's diffuse colour, if the model gives one)."""
    media_type = MESH_MEDIA_TYPES.get(shape.extension().lower())
    if media_type is None:
        return None
    source = shape.source()
    if source.is_path():
        data = Path(source.path()).read_bytes()
    else:
        data = bytes(source.in_memory().mesh_file.contents())
    sx, sy, sz = (float(v) for v in shape.scale3())
    return ModelPrimitive(
        pose=pose,
        scale=Vector3(x=sx, y=sy, z=sz),
        color=color or Color(r=1.0, g=1.0, b=1.0, a=1.0),  # the schema requires one, even unused
        override_color=color is not None,
        media_type=media_type,
        data=data,
    )


def _line(points: np.ndarray, color: Color, thickness: float = 3.0) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=IDENTITY,  # the points are in the entity's frame
        thickness=thickness,
        scale_invariant=True,
        points=[Point3(x=p[0], y=p[1], z=p[2]) for p in points],
        color=color,
    )


def PlaneEntity(entity_id: str, normals, offsets, near, color: Color) -> SceneEntity:
    """Translucent squares on the planes n_i . p = d_i, near the point ``near``."""
    cubes = [
        CubePrimitive(
            pose=_pose(PlaneTransform(n, float(d), near)),
            size=Vector3(x=PLANE_SIDE_M, y=PLANE_SIDE_M, z=0.002),
            color=color,
        )
        for n, d in zip(normals, offsets, strict=True)
    ]
    return SceneEntity(
        timestamp=_timestamp(0.0), frame_id="world", id=entity_id, lifetime=FOREVER, cubes=cubes
    )


class SceneLogger(LeafSystem):
    """Publishes /tf and /scene for Foxglove's 3D panel.

    Args:
        context: the foxglove context the MCAP writer records.
        plant, scene_graph, instance: the simulated robot (finalized).
        named_frames: frames of the robot to publish beside its bodies (nozzle, tcp).
        nozzle_frame: where the spray cone is drawn (its z axis points to the target).
        stand_off: length of the drawn spray cone, m.
        path_points: (N, 3) points of the original path.
        static_entities: more entities drawn at t = 0 (the constraint planes).

    Its input ``gun_on`` is the spray gun block's ``on``, ``p_ref_star`` the PCA's. With ``scheme``
    False (a robot replaying a plan) they are not declared: the robot, its path and the planes only.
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
    ):
        super().__init__()
        self._scheme = scheme
        self._plant = plant
        self._bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
        self._body_indices = [int(body.index()) for body in self._bodies]
        self._named = []
        for name in named_frames:
            frame = plant.GetFrameByName(name, instance)
            self._named.append((name, frame.body().name(), frame.GetFixedPoseInBodyFrame()))
        self._nozzle = nozzle_frame
        self._stand_off = float(stand_off)
        self._tf = FrameTransformsChannel("/tf", context=context)
        self._scene = SceneUpdateChannel("/scene", context=context)
        self._static = [*RobotEntities(plant, scene_graph, instance), *static_entities]
        self._static.append(
            SceneEntity(
                lifetime=FOREVER,
                timestamp=_timestamp(0.0),
                frame_id="world",
                id="path/original",
                lines=[_line(path_points, PATH_COLOR)],
            )
        )
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        if scheme:
            self._p_ref_star = self.DeclareVectorInputPort("p_ref_star", 3)
            self._gun_on_port = self.DeclareVectorInputPort("gun_on", 1)
        self._trail: list[np.ndarray] = []
        self._piece = 0
        self._gun_on = False
        self.DeclareInitializationPublishEvent(self._PublishStatic)
        # One event: a second one at 0.1 s would fire at k * 0.1 s, times that are not all the
        # ticks' own (3 * 0.1 > 600 * 0.0005), and each would add a step to the plant's integration.
        self._tf_per_path = round(PATH_PERIOD_S / TF_PERIOD_S)
        self._tf_count = 0
        self.DeclarePeriodicPublishEvent(TF_PERIOD_S, 0.0, self._Publish)

    def _Publish(self, context):
        self._PublishTf(context)
        self._tf_count += 1
        if self._scheme and self._tf_count % self._tf_per_path == 1 and self._tf_count > 1:
            self._PublishPath(context)

    def _PublishStatic(self, context):
        self._scene.log(SceneUpdate(entities=self._static), log_time=round(context.get_time() * 1e9))

    def _PublishTf(self, context):
        t = context.get_time()
        stamp, log_time = _timestamp(t), round(t * 1e9)
        poses = self._poses.Eval(context)
        transforms = [
            _transform(stamp, "world", body.name(), poses[index])
            for body, index in zip(self._bodies, self._body_indices, strict=True)
        ]
        transforms += [_transform(stamp, body, name, X_BF) for name, body, X_BF in self._named]
        self._tf.log(FrameTransforms(transforms=transforms), log_time=log_time)
        if not self._scheme:  # a robot without the scheme (a replay): no modified path, no spray
            return
        self._trail.append(self._p_ref_star.Eval(context).copy())
        on = bool(self._gun_on_port.Eval(context)[0] > 0.5)
        if on != self._gun_on:
            self._gun_on = on
            self._scene.log(self._spray(on, stamp), log_time=log_time)

    def _spray(self, on: bool, stamp: Timestamp) -> SceneUpdate:
        if not on:
            return SceneUpdate(
                deletions=[
                    SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id="spray")
                ]
            )
        length = self._stand_off
        cone = CylinderPrimitive(
            pose=Pose(position=Vector3(z=length / 2), orientation=Quaternion(w=1.0)),
            size=Vector3(x=0.6 * length, y=0.6 * length, z=length),
            bottom_scale=0.0,
            top_scale=1.0,
            color=SPRAY_COLOR,
        )
        return SceneUpdate(
            entities=[
                SceneEntity(
                    timestamp=stamp,
                    frame_id=self._nozzle,
                    id="spray",
                    lifetime=FOREVER,
                    frame_locked=True,
                    cylinders=[cone],
                )
            ]
        )

    def _PublishPath(self, context):
        if len(self._trail) < 2:
            return
        t = context.get_time()
        points = np.array(self._trail)
        self._trail = self._trail[-1:]  # the next piece starts where this one ends
        entity = SceneEntity(
            lifetime=FOREVER,
            timestamp=_timestamp(t),
            frame_id="world",
            id=f"path/modified/{self._piece}",
            lines=[_line(points, MODIFIED_PATH_COLOR)],
        )
        self._piece += 1
        self._scene.log(SceneUpdate(entities=[entity]), log_time=round(t * 1e9))


def ConstraintPlaneEntities(pca_constraints, rrs_constraints, path_centre, robot_origin) -> list[SceneEntity]:
    """Squares for every plane constraint: the PCA's near the path, the RRS's near the robot."""
    entities = []
    for i, c in enumerate(pca_constraints):
        if hasattr(c, "normals") and hasattr(c, "offsets") and not hasattr(c, "points"):
            entities.append(PlaneEntity(f"planes/pca/{i}", c.normals, c.offsets, path_centre, CANVAS_COLOR))
    for i, c in enumerate(rrs_constraints):
        if hasattr(c, "normals") and hasattr(c, "points"):
            entities.append(PlaneEntity(f"planes/rrs/{i}", c.normals, c.offsets, robot_origin, WALL_COLOR))
    return entities


def _SceneLogger(
    context, scenario, plant, scene_graph, robot, path, pca, rrs, *, path_centre, scheme=True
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
    )


def AddSceneLogger(builder, handles, context: foxglove.Context, *, name: str = "scene_log") -> SceneLogger:
    """Adds the /tf and /scene publisher of a tracking diagram (``handles`` from
    :func:`sm_drake.diagram.AddTrackingControl`), for Foxglove's 3D panel (docs/log.md), named ``name``."""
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
        ),
    )
    builder.Connect(handles.loop.body_poses_port(), scene.GetInputPort("body_poses"))
    builder.Connect(handles.path_conditioning.GetOutputPort("p_ref_star"), scene.GetInputPort("p_ref_star"))
    builder.Connect(handles.spray_gun.GetOutputPort("on"), scene.GetInputPort("gun_on"))
    return scene


def AddReplaySceneLogger(
    builder, scenario, plant, scene_graph, robot, context: foxglove.Context, *, path: np.ndarray
) -> SceneLogger:
    """Adds /tf and /scene for a robot replaying a plan with no scheme in the loop (open loop): the
    robot, ``path`` (the plan's tcp, (N, 3)) and the scenario's constraint planes."""
    pca = WorkspaceConstraints(scenario.path_conditioning)
    rrs = ConfigurationConstraints(scenario.redundancy_resolution)
    centre = PathCentre(MakePath(scenario.path), path)
    logger = _SceneLogger(
        context, scenario, plant, scene_graph, robot, path, pca, rrs, path_centre=centre, scheme=False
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
