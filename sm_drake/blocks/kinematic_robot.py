"""The robot as an integrator, q_dot = qdot_d: Section 6's model for offline execution.

"The latter [offline execution] requires the robot model (e.g., it is
typically approximated to an integrator if the low-level control of the
robot is fast enough)". This block stands in for the plant and the joint
controller together: every T_R = 5 ms it samples qdot_d, as the joint
controller would, and holds it; between samples q moves at that velocity,
exactly (a zero-order hold through an integrator needs no numerical
integration)::

    q(t) = q_k + (t - t_k) qdot_d(t_k),   t_k <= t < t_k + T_R

The sequence {qdot_d(t_0), qdot_d(t_1), ...} is the offline plan (Section 6).
Its ``state`` port has the plant's layout, so the sensors and loggers of the
online diagram read it unchanged; ``body_poses`` has the layout of
MultibodyPlant's port of that name (indexed by BodyIndex), from a model of the
robot that is only drawn, never simulated.

==================  =====  ==========  =========================================
port                size   units       meaning
==================  =====  ==========  =========================================
in  ``qdot_d``      nv     rad/s       the command
out ``qdot_d``      nv     rad/s       the command held since the last sample
out ``state``       nq+nv  rad, rad/s  [q; qdot], q integrated exactly
out ``body_poses``                     every body's pose (abstract), for drawing
out ``signals``     nv                 qdot_d
==================  =====  ==========  =========================================
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.scenario import ROBOT_PERIOD_S, Checker, FieldPaths, RobotConfig


class KinematicRobot(TickSystem):
    """The integrator robot block.

    Args:
        plant: a finalized model of the robot, used only for ``body_poses``;
            it must have one position per velocity (revolute or prismatic joints).
        instance: the robot's model instance in ``plant``.
        period: T_R, s: how often qdot_d is sampled.
        q0, qdot0: the initial state (the default context's).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        instance: ModelInstanceIndex,
        *,
        period: float = ROBOT_PERIOD_S,
        q0=None,
        qdot0=None,
    ):
        super().__init__()
        Checker("KinematicRobot").positive("period", period, "s")
        nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
        if (nq, nv) != (plant.num_positions(), plant.num_velocities()) or nq != nv:
            raise ValueError("KinematicRobot: the model must hold only the robot, one position per velocity")
        self._plant, self._instance = plant, instance
        self._plant_context = plant.CreateDefaultContext()
        self._n = nq
        self.period = float(period)
        q0 = np.zeros(nq) if q0 is None else np.asarray(q0, dtype=float)
        qdot0 = np.zeros(nv) if qdot0 is None else np.asarray(qdot0, dtype=float)
        self._qdot_d = self.DeclareVectorInputPort("qdot_d", nv)
        # State, one vector (one read per evaluation): [q_k, the held qdot_d(t_k), t_k].
        self._x = self.DeclareDiscreteState(np.concatenate([q0, qdot0, [0.0]]))
        layout = SignalLayout([("qdot_d", nv, "rad/s")])
        self._DeclareSignals(layout, self._CalcSignals, prerequisites={self.xd_ticket()})
        self._state = self.DeclareVectorOutputPort(
            "state", nq + nv, self._CalcState, prerequisites_of_calc={self.time_ticket(), self.xd_ticket()}
        )
        self.DeclareAbstractOutputPort(
            "body_poses",
            lambda: AbstractValue.Make([RigidTransform()] * plant.num_bodies()),
            self._CalcBodyPoses,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def SetState(self, context, q, qdot) -> None:
        """Sets the state at the context's time (as MultibodyPlant.SetPositions/SetVelocities would)."""
        x = np.concatenate([np.asarray(q, dtype=float), np.asarray(qdot, dtype=float), [context.get_time()]])
        context.SetDiscreteState(self._x, x)

    def _CalcSignals(self, context, s):
        s[:] = context.get_discrete_state(self._x).value()[self._n : 2 * self._n]

    def _CalcState(self, context, output):
        x = context.get_discrete_state(self._x).value()
        self.CalcState(x, context.get_time(), output.get_mutable_value())

    def CalcState(self, x, t: float, y) -> None:
        """The robot's state [q; qdot] at time ``t`` into ``y``, from ``x`` = [q_k, qdot_d(t_k), t_k]."""
        n = self._n
        qdot = x[n : 2 * n]
        y[:n] = x[:n] + (t - x[2 * n]) * qdot
        y[n:] = qdot

    def _CalcBodyPoses(self, context, output):
        output.set_value(self.BodyPoses(self._state.Eval(context)[: self._n]))

    def BodyPoses(self, q) -> list:
        """Every body's pose in the world at ``q`` (indexed by BodyIndex), as ``body_poses`` gives it."""
        self._plant.SetPositions(self._plant_context, q)
        return self._plant.get_body_poses_output_port().Eval(self._plant_context)

    def NextState(self, x, t: float, y, qdot_d) -> None:
        """A sample at time ``t``: q(t) of the state output ``y`` reached, the command ``qdot_d`` held."""
        n = self._n
        x[:n] = y[:n]  # q(t_k), reached with the previous qdot_d
        x[n : 2 * n] = qdot_d
        x[2 * n] = t

    def _Update(self, context, discrete_state):
        x = discrete_state.get_mutable_value(self._x)
        self.NextState(x, context.get_time(), self._state.Eval(context), self._qdot_d.Eval(context))


def AddKinematicRobot(
    builder,
    plant: MultibodyPlant,
    instance: ModelInstanceIndex,
    config: RobotConfig,
    *,
    period: float,
    where: str = "joint_controller",
    name: str = "kinematic_robot",
) -> KinematicRobot:
    """Adds Section 6's integrator robot on ``plant``'s model, starting at ``config``'s q0, qdot0,
    named ``name``; ``period``: T_R (``<where>.period``), how often it samples qdot_d, s."""
    with FieldPaths(where):
        block = KinematicRobot(plant, instance, period=period, q0=config.q0, qdot0=config.qdot0)
    return builder.AddNamedSystem(name, block)
