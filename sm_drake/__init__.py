"""sm-drake: integrated sliding-mode tracking (Gracia, Garelli & Sala, 2013) in Drake.

The package implements the speed auto-regulation, path conditioning and
redundancy resolution algorithms of L. Gracia, F. Garelli and A. Sala,
"Integrated sliding-mode algorithms in robot tracking applications",
Robotics and Computer-Integrated Manufacturing 29 (2013), as Drake systems.
"""

from sm_drake.robot.kinematics import (
    RobotKinematics,
    null_space_basis,
    null_space_projector,
    right_pseudo_inverse,
)
from sm_drake.robot.models import (
    PUMA560_URL,
    AddModel,
    ConfigureParser,
    LoadNamedPoses,
    MakePlant,
    ModelError,
)

__version__ = "0.1.0"

__all__ = [
    "PUMA560_URL",
    "AddModel",
    "ConfigureParser",
    "LoadNamedPoses",
    "MakePlant",
    "ModelError",
    "RobotKinematics",
    "null_space_basis",
    "null_space_projector",
    "right_pseudo_inverse",
]
