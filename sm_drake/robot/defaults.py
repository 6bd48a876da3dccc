"""Defaults for a robot other than the paper's PUMA-560: from its model, or named as missing.

The dataclass defaults of :mod:`sm_drake.scenario` are the paper's PUMA-560
(its frames, joints, q(0), 1 rad/s per joint, a 5-joint JointRange, Walls on
p1..p6). A scenario file for another robot that leaves such a field out must
not run on the PUMA's value: :func:`ApplyRobotDefaults` takes what the model
states (velocity limits, joint ranges), says so in a :class:`ScenarioNote`
naming the field and the source, and for what no model states (the tracked
point, the task joints, q(0), the characteristic points a constraint acts on)
raises one :class:`ScenarioError` naming every field that must be written.

It runs in :func:`sm_drake.load.LoadScenario`, which knows the fields a
file and its overrides wrote; a scenario built in Python states its fields
itself.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np

from sm_drake.scenario import (
    BasePoseTransform,
    JointRange,
    PointPlane,
    Scenario,
    ScenarioError,
    ScenarioNote,
    Walls,
)

# A default JointRange keeps each task joint within this fraction of its range, about its middle.
JOINT_RANGE_FRACTION = 0.9

# Fields no model states: a scenario for another robot writes them.
MUST_WRITE = ("robot.tcp_frame", "robot.task_joints", "robot.q0")


def ApplyRobotDefaults(scenario: Scenario, written: set[str], where: str = "scenario") -> Scenario:
    """A copy of ``scenario`` (for a robot other than the PUMA-560) with no PUMA value in a field
    ``written`` leaves out.

    Args:
        written: the dotted fields the scenario's file and overrides wrote
            (:func:`sm_drake.load.WrittenFields`).
        where: the scenario's file, for the messages.

    Warns:
        ScenarioNote: per field taken from the model (or kept as the paper's,
            ``limits.p_dot_max``), naming its value and its source.

    Raises:
        ScenarioError: fields no model states are not written; one line names them all.
        ModelError: the model cannot be loaded.
    """
    scenario = copy.deepcopy(scenario)
    robot, model = scenario.robot, scenario.robot.model
    missing = [name for name in MUST_WRITE if name not in written]
    rrs_written = "redundancy_resolution.constraints" in written
    constraints = scenario.redundancy_resolution.constraints if rrs_written else []
    for i, constraint in enumerate(constraints):
        at = f"redundancy_resolution.constraints.{i}"
        if isinstance(constraint, Walls | PointPlane) and f"{at}.points" not in written:
            missing.append(f"redundancy_resolution.constraints[{i}].points")
    if (
        any(isinstance(c, Walls | PointPlane) for c in constraints)
        and "robot.characteristic_frames" not in written
    ):
        missing.append("robot.characteristic_frames")
    if missing:
        raise ScenarioError(
            f"{where}: robot.model {model} is not the PUMA-560, so its values are no default: write "
            f"{', '.join(missing)}"
        )
    if "robot.characteristic_frames" not in written:
        robot.characteristic_frames = []
    if "robot.qdot0" not in written:
        robot.qdot0 = [0.0] * len(robot.q0)  # at rest

    model_facts = _ModelFacts(scenario)
    if "limits.qdot_max" not in written:
        limits = model_facts.velocity_limits(where)
        scenario.limits.qdot_max = limits
        _Note(f"limits.qdot_max not written: {_Short(limits)} rad/s, the velocity limits of {model}")
    if "limits.p_dot_max" not in written:
        _Note(
            f"limits.p_dot_max not written: the paper's {scenario.limits.p_dot_max} m/s (no model states one)"
        )
    if not rrs_written:
        joint_range = model_facts.joint_range(where)
        kept = "no Walls or ToolOrientation (the paper's, for the PUMA's cell)"
        if joint_range is None:
            scenario.redundancy_resolution.constraints = []
            _Note(
                "redundancy_resolution.constraints not written: none (a task joint of "
                f"{model} has no finite range; {kept})"
            )
        else:
            scenario.redundancy_resolution.constraints = [joint_range]
            _Note(
                "redundancy_resolution.constraints not written: a JointRange about the middle of "
                f"{JOINT_RANGE_FRACTION:.0%} of the joint ranges of {model}, "
                f"q_mid = {_Short(joint_range.q_mid)}, "
                f"dq_max = {_Short(joint_range.dq_max)} rad; {kept}"
            )
    for i, constraint in enumerate(constraints):
        at = f"redundancy_resolution.constraints.{i}"
        if isinstance(constraint, JointRange) and not {f"{at}.q_mid", f"{at}.dq_max"} <= written:
            joint_range = model_facts.joint_range(where, at=f"redundancy_resolution.constraints[{i}]")
            for name in ("q_mid", "dq_max"):
                if f"{at}.{name}" not in written:
                    value = getattr(joint_range, name)
                    setattr(constraint, name, value)
                    _Note(
                        f"redundancy_resolution.constraints[{i}].{name} not written: {_Short(value)} rad, "
                        "from "
                        f"{JOINT_RANGE_FRACTION:.0%} of the joint ranges of {model}"
                    )
    if "spray_gun.nozzle_frame" not in written and not model_facts.has_frame(scenario.spray_gun.nozzle_frame):
        scenario.spray_gun.nozzle_frame = robot.tcp_frame
        _Note(
            f"spray_gun.nozzle_frame not written: the tcp frame {robot.tcp_frame!r} ({model} has no 'nozzle')"
        )
    return scenario


class _ModelFacts:
    """What the model states, loaded once when first asked."""

    def __init__(self, scenario: Scenario):
        self._robot = scenario.robot
        self._plant = None

    def _load(self):
        if self._plant is None:
            from sm_drake.robot.models import MakePlant

            robot = self._robot
            self._plant, self._instance = MakePlant(
                robot.model, packages=robot.packages, base_pose=BasePoseTransform(robot.base_pose)
            )
        return self._plant, self._instance

    def velocity_limits(self, where: str) -> list[float]:
        """The model's velocity limits, one per velocity (rad/s); ScenarioError if one is not stated."""
        plant, instance = self._load()
        upper = plant.GetVelocityUpperLimits()
        lower = plant.GetVelocityLowerLimits()
        limits = []
        for index in plant.GetJointIndices(instance):
            joint = plant.get_joint(index)
            for k in range(joint.num_velocities()):
                v = joint.velocity_start() + k
                limit = min(upper[v], -lower[v])
                if not (np.isfinite(limit) and limit > 0):
                    raise ScenarioError(
                        f"{where}: limits.qdot_max not written, and joint {joint.name()!r} of "
                        f"{self._robot.model} states no velocity limit: write limits.qdot_max (rad/s)"
                    )
                limits.append((joint.velocity_start() + k, float(limit)))
        return [limit for _, limit in sorted(limits)]

    def joint_range(self, where: str, at: str | None = None) -> JointRange | None:
        """A JointRange about the middle of each task joint's range; None (or, with ``at``, ScenarioError)
        if a range is not finite."""
        plant, instance = self._load()
        q_mid, dq_max = [], []
        for name in self._robot.task_joints:
            if not plant.HasJointNamed(name, instance):
                raise ScenarioError(
                    f"{where}: robot.task_joints names {name!r}, a joint {self._robot.model} lacks"
                )
            joint = plant.GetJointByName(name, instance)
            low, high = joint.position_lower_limits(), joint.position_upper_limits()
            if joint.num_positions() != 1 or not np.all(np.isfinite([*low, *high])):
                if at is None:
                    return None
                raise ScenarioError(
                    f"{where}: {at}.q_mid and dq_max not written, and joint {name!r} of {self._robot.model} "
                    "has no finite range: write them (rad, one per robot.task_joints)"
                )
            q_mid.append(round(float(low[0] + high[0]) / 2, 6))
            dq_max.append(round(JOINT_RANGE_FRACTION * float(high[0] - low[0]), 6))
        return JointRange(q_mid=q_mid, dq_max=dq_max)

    def has_frame(self, name: str) -> bool:
        plant, instance = self._load()
        return plant.HasFrameNamed(name, instance)


def _Note(message: str) -> None:
    warnings.warn(ScenarioNote(message), stacklevel=3)


def _Short(values) -> str:
    return "[" + ", ".join(f"{float(x):.6g}" for x in values) + "]"
