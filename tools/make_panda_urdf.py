"""Writes models/panda/panda.urdf from the Robotics Toolbox's Franka Emika Panda (models.DH.Panda).

The toolbox's model carries the Panda's modified-DH kinematics (Franka's own
parameters) and a set of identified link masses, centres of mass and
inertias; this script turns them into a URDF for Drake, adds Franka's
effort and speed limits, a spray gun on the flange and the frames a
scenario names, and draws each link as cylinders along its DH offsets.

    .venv/bin/python tools/make_panda_urdf.py          # rewrites models/panda/panda.urdf

tests/test_panda.py holds the URDF to the toolbox's model (forward
kinematics and inverse dynamics at random states).
"""

from __future__ import annotations

import importlib.metadata
import math
from pathlib import Path

import numpy as np
import roboticstoolbox as rtb
from pydrake.math import RollPitchYaw, RotationMatrix

OUT = Path(__file__).resolve().parents[1] / "models" / "panda" / "panda.urdf"
# Franka's datasheet (also the rtb-data description's <limit> tags): N m and rad/s per joint.
EFFORT = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
VELOCITY = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
HAND = 0.103  # flange to the tool's point in models.DH.Panda's tool transform, m
STAND_OFF = 0.15  # the spray gun's nozzle to the tracked (painted) point, m
# The gun is mounted square to the flange: its axis is the tool frame's x (the tool frame is
# models.DH.Panda's: HAND along the flange's z, turned -pi/4 about it), so that the arm in its
# ready posture (flange down) sprays a wall in front of it.
GUN_RPY = (0.0, math.pi / 2, -math.pi / 4)
LINK_RADIUS = 0.045  # the drawn links, m


def _xyz(v) -> str:
    return " ".join(f"{x:.10g}" for x in v)


def _cylinder(start, end, radius: float, material: str) -> str:
    """A visual cylinder from ``start`` to ``end`` (link frame), or nothing for a zero length."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(end - start))
    if length < 1e-9:
        return ""
    rpy = RollPitchYaw(RotationMatrix.MakeFromOneVector(end - start, 2)).vector()
    return (
        f'    <visual><origin xyz="{_xyz((start + end) / 2)}" rpy="{_xyz(rpy)}"/>'
        f'<geometry><cylinder radius="{radius}" length="{length:.10g}"/></geometry>'
        f'<material name="{material}"/></visual>\n'
    )


def _GunPoint(distance: float) -> np.ndarray:
    """The point ``distance`` beyond the nozzle on the gun's axis, in the flange's frame."""
    axis = RollPitchYaw(*GUN_RPY).ToRotationMatrix().matrix()[:, 2]
    return np.array([0.0, 0.0, HAND]) + distance * axis


def _link(name: str, link=None, visuals: str = "") -> str:
    inertial = ""
    if link is not None:
        I = np.asarray(link.I)  # noqa: E741 - the inertia, about the centre of mass, in the link's (DH) frame
        inertial = (
            f'    <inertial><origin xyz="{_xyz(link.r)}"/><mass value="{link.m:.10g}"/>'
            f'<inertia ixx="{I[0, 0]:.10g}" iyy="{I[1, 1]:.10g}" izz="{I[2, 2]:.10g}" '
            f'ixy="{I[0, 1]:.10g}" ixz="{I[0, 2]:.10g}" iyz="{I[1, 2]:.10g}"/></inertial>\n'
        )
    return f'  <link name="{name}">\n{inertial}{visuals}  </link>\n'


def MakeUrdf() -> str:
    robot = rtb.models.DH.Panda()
    version = importlib.metadata.version("roboticstoolbox-python")
    links = robot.links
    parts = [
        '<?xml version="1.0"?>\n',
        "<!--\n"
        "  Franka Emika Panda (7 joints) with a spray gun, for sm-drake. Written by\n"
        "  tools/make_panda_urdf.py: edit that script, not this file.\n\n"
        "  Units: metres, radians, kilograms, kg m^2, newton metres.\n\n"
        "  Sources\n"
        f"  [R]  P. Corke, roboticstoolbox-python {version}, models/DH/Panda.py: Franka's\n"
        "       modified-DH kinematics and identified link masses, centres of mass and\n"
        "       inertias (about the centre of mass, in the link's DH frame).\n"
        "  [F]  Franka Emika, Panda datasheet / control parameters\n"
        "       (frankaemika.github.io/docs/control_parameters.html): joint ranges,\n"
        "       torque limits 87 N m (joints 1-4) and 12 N m (5-7), speed limits\n"
        "       2.175 rad/s (1-4) and 2.61 rad/s (5-7).\n\n"
        "  Frames: link i's frame is [R]'s modified-DH frame i (z along joint i), so\n"
        "  joint i's origin in link i-1 is Rx(alpha) Tx(a) Tz(d): xyz = (a, -d sin alpha,\n"
        "  d cos alpha), rpy = (alpha, 0, 0). The flange is link 7's origin. The spray\n"
        f"  gun replaces the hand: its nozzle is at [R]'s tool point ({HAND} m along the flange's z),\n"
        "  its axis (the nozzle's z) square to the flange, along [R]'s tool x (turned -pi/4),\n"
        f"  and the tracked point tcp is {STAND_OFF} m beyond the nozzle on that axis.\n"
        "  Not modelled: the motors' rotor inertia and joint friction ([R] has none).\n"
        "-->\n",
        '<robot name="panda" xmlns:drake="http://drake.mit.edu">\n',
        '  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>\n',
        '  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>\n',
        '  <material name="orange"><color rgba="0.95 0.55 0.1 1"/></material>\n',
        '  <link name="world"/>\n',
    ]
    base_height = links[0].d  # joint 1's origin above the base
    parts.append(_link("panda_link0", visuals=_cylinder([0, 0, 0], [0, 0, base_height], 0.06, "white")))
    parts.append(
        '  <joint name="base_weld" type="fixed"><parent link="world"/><child link="panda_link0"/></joint>\n'
    )
    origins = []  # joint i's origin in link i-1: (xyz, alpha, a, d)
    for link in links:
        a, d, alpha = link.a, link.d, link.alpha
        origins.append(([a, -d * math.sin(alpha), d * math.cos(alpha)], alpha, a, d))
    for i, link in enumerate(links, start=1):
        joint = f'<geometry><sphere radius="{LINK_RADIUS + 0.01}"/></geometry><material name="dark"/>'
        visuals = f"    <visual>{joint}</visual>\n"
        if i < len(links):  # the next joint's offsets, drawn in this link's frame
            _, alpha, a, d = origins[i]
            corner = [a, 0.0, 0.0]
            visuals += _cylinder([0, 0, 0], corner, LINK_RADIUS, "white")
            visuals += _cylinder(corner, [a, -d * math.sin(alpha), d * math.cos(alpha)], LINK_RADIUS, "white")
        else:  # the spray gun on the flange
            visuals += _cylinder([0, 0, 0], [0, 0, HAND], 0.03, "orange")
            visuals += _cylinder([0, 0, HAND], _GunPoint(0.06), 0.02, "orange")
        parts.append(_link(f"panda_link{i}", link, visuals))
        xyz, alpha, _, _ = origins[i - 1]
        low, high = link.qlim
        parent = f"panda_link{i - 1}"
        parts.append(
            f'  <joint name="panda_joint{i}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="panda_link{i}"/>\n'
            f'    <origin xyz="{_xyz(xyz)}" rpy="{alpha:.10g} 0 0"/><axis xyz="0 0 1"/>\n'
            f'    <limit lower="{low:.10g}" upper="{high:.10g}" '
            f'effort="{EFFORT[i - 1]:g}" velocity="{VELOCITY[i - 1]:g}"/>\n'
            "  </joint>\n"
        )
    gun = _xyz(GUN_RPY)
    parts += [
        "  <!-- Frames for the controller (Drake's <frame> extension). -->\n",
        '  <frame name="elbow" link="panda_link4" xyz="0 0 0" rpy="0 0 0"/>\n',
        '  <frame name="forearm" link="panda_link5" xyz="0 0 0" rpy="0 0 0"/>\n',
        '  <frame name="wrist" link="panda_link6" xyz="0 0 0" rpy="0 0 0"/>\n',
        '  <frame name="flange" link="panda_link7" xyz="0 0 0" rpy="0 0 0"/>\n',
        f'  <frame name="nozzle" link="panda_link7" xyz="0 0 {HAND}" rpy="{gun}"/>\n',
        f'  <frame name="tcp" link="panda_link7" xyz="{_xyz(_GunPoint(STAND_OFF))}" rpy="{gun}"/>\n',
    ]
    for i in range(1, len(links) + 1):
        parts.append(
            f'  <transmission name="panda_joint{i}_transmission">'
            "<type>transmission_interface/SimpleTransmission</type>\n"
            f'    <joint name="panda_joint{i}"/><actuator name="panda_joint{i}_motor"/></transmission>\n'
        )
    parts.append("</robot>\n")
    return "".join(parts)


if __name__ == "__main__":
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(MakeUrdf())
    print(f"wrote {OUT}")
