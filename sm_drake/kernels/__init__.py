"""Compiled kernels of the blocks' arithmetic, and how the blocks choose them.

``_kernels`` (C, built by pip at install: ``hatch_build.py``) holds one tick of
the SAA, the PCA and the RRS with the sensors held, and the kinematics of a
robot's joint tree at a new sensor sample (positions, point Jacobians, bias
accelerations). Each block is still a Drake ``LeafSystem``: its ``_CalcSignals``
reads its ports and calls its kernel with the constants packed here at
construction. The numpy code of each block (and Drake's kinematics) is the
reference the tests hold every kernel against, and stays selectable:

    SM_DRAKE_KERNELS=numpy sm-drake run     # the numpy reference (and Drake's kinematics)
    SM_DRAKE_KERNELS=compiled sm-drake run  # the compiled kernels, an error if they are not built

Unset, the compiled kernels are used when the extension is built, the numpy
reference otherwise (a checkout on ``PYTHONPATH`` without ``pip install``).
The choice is read when a block is made. The kernels are compiled without
fast-math and without fused multiply-adds and add in the numpy code's order;
numpy's BLAS products may round differently, so the two runs agree to the
last bits, not bit for bit (BENCHMARKS.md gives the measured differences).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

try:
    from sm_drake.kernels import _kernels
except ImportError:  # not built: a checkout used without pip install
    _kernels = None

ENVIRONMENT = "SM_DRAKE_KERNELS"
CHOICES = ("compiled", "numpy")


def Selected() -> str:
    """``"compiled"`` or ``"numpy"``: what the blocks made now will use (``SM_DRAKE_KERNELS``).

    Raises:
        ValueError: the variable names neither, or asks for the compiled kernels that are not built.
    """
    choice = os.environ.get(ENVIRONMENT, "").strip().lower()
    if choice == "":
        return "compiled" if _kernels is not None else "numpy"
    if choice not in CHOICES:
        raise ValueError(f"{ENVIRONMENT} must be compiled or numpy, got {choice!r}")
    if choice == "compiled" and _kernels is None:
        raise ValueError(
            f"{ENVIRONMENT}=compiled but the compiled kernels are not built: pip install -e . (or make)"
        )
    return choice


def Compiled():
    """The compiled kernels' module if the blocks made now should use it, else None."""
    return _kernels if Selected() == "compiled" else None


MAX_CONSTRAINTS = 4096  # per block, in the compiled kernels (more: the numpy reference)


def UnpackRrsSample(packed: np.ndarray, n: int, h: int, k: int) -> tuple:
    """The RRS kernel's sample as the numpy reference's: (J+, N, sigma, gradient, curvature, points,
    sigma_min)."""
    sizes = [3 * n, n * n, h, h * n, h, 3 * k]
    parts, start = [], 0
    for size in sizes:
        parts.append(packed[start : start + size])
        start += size
    J_pinv, N, sigma, gradient, curvature, points = parts
    return (
        J_pinv.reshape(n, 3),
        N.reshape(n, n),
        sigma,
        gradient.reshape(h, n),
        curvature,
        points,
        packed[start],
    )


def RrsParams(*, n, nv, h, k, alpha, amplitude, bound_factor, a, measured, qdot_max, K, task):
    """The RRS kernel's constants (task: the task joints' indices in the velocity vector)."""
    task = np.arange(nv)[task]
    saturate = qdot_max is not None
    head = [n, nv, h, 3 * k, alpha, amplitude, bound_factor, a, float(measured), float(saturate)]
    rate = 1.0 / (alpha * K) - 1.0
    limits = qdot_max if saturate else np.ones(nv)
    return np.concatenate([head, K, rate, task, limits]).astype(float)


def RrsSampleSize(n: int, h: int, k: int) -> int:
    """The size of the RRS kernel's sample: J+ (n x 3), N (n x n), sigma, gradient, curvature, the k
    points, sigma_min."""
    return 3 * n + n * n + h * (2 + n) + 3 * k + 1


# -------------------------------------------------------------------------------------- kinematics

_TYPES = {"weld": 0, "revolute": 1, "prismatic": 2}


def _pose(X) -> list[float]:
    return [*X.rotation().matrix().ravel(), *X.translation()]


def KinematicsParams(plant, instance, frames: Sequence, plant_columns: Sequence[int]):
    """The kinematics kernel's constants for ``frames`` of ``plant`` (a finalized MultibodyPlant).

    The tree is the joints from the world to the frames' bodies, read from the
    plant; ``plant_columns`` are the task joints' velocity indices in the
    plant's v, the columns of every Jacobian. None if a joint on the way is
    not revolute, prismatic or welded, or belongs to another model instance.
    """
    world = plant.world_body().index()
    instance_q = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions()))
    instance_v = plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities()))
    joint_of_child = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        joint_of_child[joint.child_body().index()] = joint
    order: list = []  # bodies, parents first

    def add(body_index):
        if body_index == world or body_index in order:
            return
        joint = joint_of_child.get(body_index)
        if joint is None:
            raise LookupError
        add(joint.parent_body().index())
        order.append(body_index)

    try:
        for frame in frames:
            add(frame.body().index())
    except LookupError:  # a body without a joint: not a tree from the world
        return None
    columns = {int(c): i for i, c in enumerate(plant_columns)}
    params = [len(order), len(frames), len(plant_columns)]
    for body_index in order:
        joint = joint_of_child[body_index]
        kind = _TYPES.get(joint.type_name())
        if kind is None:
            return None
        parent = joint.parent_body().index()
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        X_MC = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse()
        axis, q_index, v_index, column = np.zeros(3), -1, -1, -1
        if kind == 0:
            X_PF = X_PF.multiply(joint.X_FM())
        else:
            if joint.model_instance() != instance:
                return None
            axis = joint.revolute_axis() if kind == 1 else joint.translation_axis()
            q_index = int(np.flatnonzero(instance_q == joint.position_start())[0])
            v_index = int(np.flatnonzero(instance_v == joint.velocity_start())[0])
            column = columns.get(joint.velocity_start(), -1)
        params += [-1 if parent == world else order.index(parent), kind, q_index, v_index, column]
        params += [*_pose(X_PF)[:9], *_pose(X_PF)[9:], *axis, *_pose(X_MC), 0.0, 0.0, 0.0]
    for frame in frames:
        params += [order.index(frame.body().index()), *_pose(frame.GetFixedPoseInBodyFrame())]
    return np.array(params, dtype=float)


def KinematicsOut(num_frames: int, n: int) -> int:
    """The size of the kinematics kernel's output for ``num_frames`` frames and n task joints."""
    return num_frames * (21 + 6 * n)


def KinematicsViews(num_frames: int, n: int) -> dict[str, tuple[slice, tuple[int, ...]]]:
    """Where RobotKinematics' quantities are in the kinematics kernel's output for the frames tcp, tool,
    then the k = ``num_frames`` - 2 characteristic points: name -> (slice, shape).

    The output holds, for every frame f in turn, p (3), then R (9), Jv (3 x n), Jw (3 x n), the bias
    translational (3) and angular (3) accelerations, the velocity Jv v (3)."""
    f, k = num_frames, num_frames - 2
    p, R, Jv = 0, 3 * f, 12 * f
    Jw = Jv + 3 * n * f
    a = Jw + 3 * n * f
    alpha = a + 3 * f
    velocity = alpha + 3 * f
    return {
        "p": (slice(p, p + 3), (3,)),
        "P": (slice(p + 6, p + 3 * f), (k, 3)),
        "a": (slice(R + 9, R + 18), (3, 3)),  # the tool's rotation (its axis is R @ the axis in its frame)
        "J": (slice(Jv, Jv + 3 * n), (3, n)),
        "Jp": (slice(Jv + 6 * n, Jv + 3 * n * f), (k, 3, n)),
        "Jw": (slice(Jw + 3 * n, Jw + 6 * n), (3, n)),
        "Ab": (slice(a + 6, a + 3 * f), (k, 3)),
        "alpha_tool": (slice(alpha + 3, alpha + 6), (3,)),
        "p_dot": (slice(velocity, velocity + 3), (3,)),  # the tcp's velocity J v, summed in column order
    }


__all__ = [
    "CHOICES",
    "ENVIRONMENT",
    "MAX_CONSTRAINTS",
    "Compiled",
    "KinematicsOut",
    "KinematicsParams",
    "KinematicsViews",
    "RrsParams",
    "RrsSampleSize",
    "Selected",
    "UnpackRrsSample",
]
