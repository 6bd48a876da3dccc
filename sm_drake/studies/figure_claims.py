"""What the paper's text states for each figure (Section 7.4), checked against a log: each check
returns None when the log shows the result, else what departs from it.

The constraints and speeds are judged as a run's summary and exit 6 judge them
(:mod:`sm_drake.run.metrics`): the RRS's sigma and the tcp's speed of the true
robot (the log's /robot, every tick), not the sampled values the blocks saw,
so a caption cannot say a claim holds while ``sm-drake run`` exits 6.
"""

from __future__ import annotations

import numpy as np

from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints, ConfigurationSigmaAlong
from sm_drake.robot.plant import MakeKinematics, MakeRobotModel
from sm_drake.run.metrics import CONSTRAINT_TOLERANCE, SPEED_TOLERANCE, AfterTransient, TcpVelocity
from sm_drake.scenario import JointSpeedLimits
from sm_drake.studies.figure_log import Log


def _worst(t: np.ndarray, excess: np.ndarray, names: list[str]) -> str:
    """'<name> by <x> at t = <s> s' for the largest entry of excess (ticks x names)."""
    k, i = np.unravel_index(np.argmax(excess), excess.shape)
    return f"{names[i]} by {excess[k, i]:.3g} at t = {t[k]:.3f} s"


def EveryPcaConstraintActs(log: Log) -> str | None:
    names = log.constraints["path_conditioning"]
    acted = log.channels["/path_conditioning"]["active"].any(axis=0)
    idle = [name for name, a in zip(names, acted, strict=True) if not a]
    return f"never active here: {', '.join(idle)}" if idle else None


def PStarWithinThePlanes(log: Log) -> str | None:
    sigma = log.channels["/path_conditioning"]["sigma"]
    if sigma.size == 0 or sigma.max() <= CONSTRAINT_TOLERANCE:
        return None
    worst = _worst(log.t["/path_conditioning"], sigma, log.constraints["path_conditioning"])
    return f"p*_ref leaves the planes: {worst} m"


def FourRrsConstraintsAct(log: Log) -> str | None:
    acted = int(log.channels["/redundancy_resolution"]["active"].any(axis=0).sum())
    return None if acted >= 4 else f"{acted} C-space constraints act here"


def _TrueRobot(log: Log):
    """(t, q, qdot) of the true robot, its kinematics and its RRS constraints as the scenario makes
    them (None when the log's RRS ran others too, a library user's own: then the logged sigma)."""
    derived = log.derived
    if "robot" not in derived:
        scenario = log.scenario
        kinematics = MakeKinematics(scenario.robot, *MakeRobotModel(scenario.robot))
        constraints = ConfigurationConstraints(scenario.redundancy_resolution)
        names = [name for c in constraints for name in c.names]
        same = names == log.constraints["redundancy_resolution"]
        robot = log.channels["/robot"]
        derived["robot"] = (
            log.t["/robot"],
            robot["q"],
            robot["qdot"],
            kinematics,
            constraints if same else None,
        )
    return derived["robot"]


def RrsConstraintsHold(log: Log) -> str | None:
    t, q, _, kinematics, constraints = _TrueRobot(log)
    if constraints is None:
        t, sigma = log.t["/redundancy_resolution"], log.channels["/redundancy_resolution"]["sigma"]
    else:
        sigma = ConfigurationSigmaAlong(constraints, kinematics, q)
    after = AfterTransient(t, log.scenario.simulation.transient)
    sigma = sigma[after]
    if sigma.size == 0 or sigma.max() <= CONSTRAINT_TOLERANCE:
        return None
    names = log.constraints["redundancy_resolution"]
    return f"violated after the transient: {_worst(t[after], sigma, names)} (m, 1 or rad)"


def LambdaWaitsThenRuns(log: Log) -> str | None:
    lambda_dot = log.channels["/speed_auto_regulation"]["lambda_dot"]
    lambda_dot_d = log.scenario.speed_auto_regulation.lambda_dot_d
    if lambda_dot[0] != 0:
        return f"lambda_dot starts at {lambda_dot[0]:.3g}, not 0"
    if lambda_dot.max() < 0.99 * lambda_dot_d:
        return f"lambda_dot never reaches lambda_dot_d = {lambda_dot_d:g} (at most {lambda_dot.max():.3g})"
    return None


def SpeedsWithinLimitsAfterTheStart(log: Log) -> str | None:
    p_dot_max, transient = log.scenario.limits.p_dot_max, log.scenario.simulation.transient
    found = []
    t, q, qdot, kinematics, _ = _TrueRobot(log)
    after = AfterTransient(t, transient)
    speed = np.linalg.norm(TcpVelocity(kinematics, q[after], qdot[after]), axis=1)
    if speed.size and speed.max() > p_dot_max * (1 + SPEED_TOLERANCE):
        found.append(f"the tcp speed reaches {speed.max():.3f} m/s (limit {p_dot_max:g})")
    qdot = np.abs(qdot)
    limits = JointSpeedLimits(log.scenario.limits, qdot.shape[1])
    if after.any():
        peak = qdot[after].max(axis=0)
        for i in np.flatnonzero(peak > limits * (1 + SPEED_TOLERANCE)):
            found.append(f"joint {i + 1} reaches {peak[i]:.3f} rad/s (limit {limits[i]:g})")
    return f"after {transient:g} s, {'; '.join(found)}" if found else None
