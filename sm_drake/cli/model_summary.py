"""``sm-drake model``: a robot model's joints, actuators, frames and named poses (:func:`model_summary`)."""

from __future__ import annotations

import numpy as np

from sm_drake.robot.models import PUMA560_TCP_FRAME, LoadNamedPoses, MakePlant, ModelError


def model_summary(source: str, poses_source: str | None = None) -> str:
    """A human-readable summary of the robot model in ``source``."""
    from sm_drake.robot.kinematics import RobotKinematics

    plant, instance = MakePlant(source)
    lines = [f"model {plant.GetModelInstanceName(instance)!r} from {source}"]
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    mass = sum(body.default_mass() for body in bodies)
    lines.append(
        f"  {plant.num_positions(instance)} positions, {plant.num_actuators(instance)} actuators, "
        f"{len(bodies)} bodies, {mass:.3f} kg in all"
    )
    lines.append("")
    lines.append(
        f"  {'joint':<10} {'lower':>8} {'upper':>8} {'damping':>8} {'effort':>7} "
        f"{'gear':>8} {'rotor':>9} {'reflected':>9}"
    )
    lines.append(
        f"  {'':<10} {'rad':>8} {'rad':>8} {'N m s':>8} {'N m':>7} {'':>8} {'kg m2':>9} {'kg m2':>9}"
    )
    actuators = {
        plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
        for i in plant.GetJointActuatorIndices(instance)
    }
    joint_names = []
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() != 1:
            continue
        joint_names.append(joint.name())
        actuator = actuators.get(joint.name())
        effort = f"{actuator.effort_limit():7.1f}" if actuator else f"{'-':>7}"
        gear = actuator.default_gear_ratio() if actuator else 1.0
        rotor = actuator.default_rotor_inertia() if actuator else 0.0
        lines.append(
            f"  {joint.name():<10} {joint.position_lower_limits()[0]:8.4f} "
            f"{joint.position_upper_limits()[0]:8.4f} {joint.default_damping_vector()[0]:8.4f} "
            f"{effort} {gear:8.4f} {rotor:9.2e} {rotor * gear**2:9.4f}"
        )
    joint_frames = set()
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        joint_frames |= {joint.frame_on_parent().index(), joint.frame_on_child().index()}
    frames = sorted(
        plant.get_frame(i).name()
        for i in plant.GetFrameIndices(instance)
        if not plant.get_frame(i).is_body_frame() and i not in joint_frames
    )
    lines.append("")
    lines.append(f"  frames: {', '.join(frames)}")

    if poses_source is not None:
        poses = LoadNamedPoses(poses_source)
        lower = plant.GetPositionLowerLimits()
        upper = plant.GetPositionUpperLimits()
        lines.append("  named poses (rad):")
        for name, q in poses.items():
            if len(q) != plant.num_positions(instance):
                raise ModelError(
                    f"{poses_source}: pose {name!r} has {len(q)} angles; "
                    f"the model has {plant.num_positions(instance)} positions"
                )
            inside = "" if np.all((lower <= q) & (q <= upper)) else "   (outside the joint limits)"
            lines.append(f"    {name:<4} {np.array2string(q, precision=4, separator=', ')}{inside}")
        if "q0" in poses and plant.HasFrameNamed(PUMA560_TCP_FRAME, instance):
            kinematics = RobotKinematics(
                plant, instance, tcp_frame=PUMA560_TCP_FRAME, task_joints=joint_names
            )
            kinematics.set_positions(poses["q0"])
            p = kinematics.tcp_position()
            lines.append("")
            lines.append(f"  at q0: tcp p = {np.array2string(p, precision=4, separator=', ')} m")
            axis = np.array2string(kinematics.tool_axis(), precision=4, separator=", ")
            lines.append(f"         tool axis = {axis}, beta = {kinematics.beta() * 1e3:.2f} mrad")
    return "\n".join(lines)
