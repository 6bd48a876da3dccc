"""Drake's Meshcat beside the log: the robot, its path and the constraint planes, live or replayed."""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Rgba

from sm_drake.log.foxglove_entities import PLANE_SIDE_M, PlaneTransform
from sm_drake.paths import PathCentre, PathSamples

MESHCAT_RATE_HZ = 32  # about how often Meshcat draws the robot


def MeshcatPeriod(tick: float) -> float:
    """Meshcat's publishing period on the tick grid: ``tick`` times the power of 2 nearest
    1 / :data:`MESHCAT_RATE_HZ` (0.032 s at 0.5 ms). Every publish then falls on a tick's time to
    the bit (a product by a power of 2 is exact), so it adds no integration step: a run with
    Meshcat is the run without it."""
    ticks = 2 ** max(0, round(math.log2(1 / (MESHCAT_RATE_HZ * tick))))
    return ticks * tick


def AddMeshcat(builder, handles, meshcat: Meshcat, *, tick: float) -> MeshcatVisualizer:
    """Adds Drake's Meshcat visualizer of a tracking diagram's robot (``handles`` from
    :func:`sm_drake.diagram.AddTrackingControl`, online), publishing on the grid of ``tick`` (the
    algorithm period, s: :func:`MeshcatPeriod`), and draws the path and the constraint planes."""
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, handles.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=MeshcatPeriod(tick))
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
