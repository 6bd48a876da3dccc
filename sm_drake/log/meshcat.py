"""Drake's Meshcat beside the log: the robot, its path and the constraint planes, live or replayed."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Rgba

from sm_drake.log.foxglove_entities import PLANE_SIDE_M, PlaneTransform
from sm_drake.paths import PathCentre, PathSamples


def AddMeshcat(builder, handles, meshcat: Meshcat) -> MeshcatVisualizer:
    """Adds Drake's Meshcat visualizer of a tracking diagram's robot (``handles`` from
    :func:`sm_drake.diagram.AddTrackingControl`, online), and draws the path and the constraint planes."""
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, handles.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
    )
    source = handles.path_source
    _, points = PathSamples(source.path, source.lambda_start, source.lambda_end)
    meshcat.SetLine("paths/original", points.T, 2.0, Rgba(0.55, 0.55, 0.6, 1.0))
    centre = PathCentre(source.path, points)
    for group, constraints, near, rgba in (
        ("pca", handles.path_conditioning.constraints, centre, Rgba(0.2, 0.45, 0.95, 0.25)),
        ("rrs", handles.redundancy_resolution.constraints, np.zeros(3), Rgba(0.9, 0.2, 0.2, 0.2)),
    ):
        for i, c in enumerate(constraints):
            if not (hasattr(c, "normals") and hasattr(c, "offsets")):
                continue
            for j, (n, d) in enumerate(zip(c.normals, c.offsets, strict=True)):
                path = f"planes/{group}/{i}/{j}"
                meshcat.SetObject(path, Box(PLANE_SIDE_M, PLANE_SIDE_M, 0.002), rgba)
                meshcat.SetTransform(path, PlaneTransform(n, d, near))
    return visualizer
