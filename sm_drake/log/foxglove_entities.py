"""The 3D scene's pieces as Foxglove messages: the robot drawn from its model's illustration
geometry, the constraints' planes, lines, poses and frame transforms
(:mod:`sm_drake.log.foxglove_scene` logs them; :mod:`sm_drake.log.meshcat` draws the planes too).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    ModelPrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SpherePrimitive,
    Timestamp,
    Vector3,
)
from pydrake.geometry import Box, Convex, Cylinder, Mesh, Role, Sphere
from pydrake.math import RigidTransform, RotationMatrix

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


def Stamp(t: float) -> Timestamp:
    """A time in s as Foxglove's Timestamp (whole nanoseconds)."""
    nsec = round(t * 1e9)
    return Timestamp(nsec // 1_000_000_000, nsec % 1_000_000_000)


def _vector_quaternion(X: RigidTransform) -> tuple[Vector3, Quaternion]:
    p = X.translation()
    q = X.rotation().ToQuaternion()
    return Vector3(x=p[0], y=p[1], z=p[2]), Quaternion(x=q.x(), y=q.y(), z=q.z(), w=q.w())


def _pose(X: RigidTransform) -> Pose:
    position, orientation = _vector_quaternion(X)
    return Pose(position=position, orientation=orientation)


def TransformOf(stamp: Timestamp, parent: str, child: str, X: RigidTransform) -> FrameTransform:
    """``X`` (the pose of ``child`` in ``parent``) as one of /tf's FrameTransforms."""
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
                    timestamp=Stamp(t),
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


def Line(points: np.ndarray, color: Color, thickness: float = 3.0) -> LinePrimitive:
    """A line strip through ``points`` (m, in the entity's frame)."""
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
    return SceneEntity(timestamp=Stamp(0.0), frame_id="world", id=entity_id, lifetime=FOREVER, cubes=cubes)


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
