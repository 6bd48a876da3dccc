"""sm-drake: integrated sliding-mode tracking (Gracia, Garelli & Sala, 2013) in Drake.

The package implements the speed auto-regulation, path conditioning and
redundancy resolution algorithms of L. Gracia, F. Garelli and A. Sala,
"Integrated sliding-mode algorithms in robot tracking applications",
Robotics and Computer-Integrated Manufacturing 29 (2013), as Drake systems.

Layout: ``sm_drake.blocks`` (the blocks of Fig. 1), ``sm_drake.robot`` (the
model and its kinematics), ``sm_drake.scenario`` and ``sm_drake.constraints``
(what a run is made of), ``sm_drake.load`` (loading a scenario),
``sm_drake.diagram`` (Fig. 1 wired), ``sm_drake.log`` (MCAP, Foxglove,
Meshcat), ``sm_drake.run`` (one run, its summary and checks),
``sm_drake.plan`` (Section 6's plans), ``sm_drake.studies`` (figures,
benchmarks, baselines, Monte Carlo) and ``sm_drake.cli`` (the command line).

The names below load on first use (importing the package loads no Drake).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "RobotKinematics": "sm_drake.robot.kinematics",
    "null_space_basis": "sm_drake.robot.kinematics",
    "null_space_projector": "sm_drake.robot.kinematics",
    "right_pseudo_inverse": "sm_drake.robot.kinematics",
    "PUMA560_URL": "sm_drake.robot.models",
    "AddModel": "sm_drake.robot.models",
    "ConfigureParser": "sm_drake.robot.models",
    "LoadNamedPoses": "sm_drake.robot.models",
    "MakePlant": "sm_drake.robot.models",
    "ModelError": "sm_drake.robot.models",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sm_drake' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
