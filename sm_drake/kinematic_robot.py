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

=================  =======  =====  ========================================
port               size     units  meaning
=================  =======  =====  ========================================
in  ``qdot_d``     nv       rad/s  desired joint velocities (RRS)
out ``state``      nq + nv         [q(t); qdot(t)], as the plant's state port
out ``body_poses``                 every body's pose in the world, X_WB
out ``signals``                    qdot_d as sampled at the last T_R instant
=================  =======  =====  ========================================
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex

from sm_drake.joint_controller import ROBOT_PERIOD_S
from sm_drake.signals import SignalLayout, TickSystem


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
        nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
        if (nq, nv) != (plant.num_positions(), plant.num_velocities()) or nq != nv:
            raise ValueError("KinematicRobot: the model must hold only the robot, one position per velocity")
        self._plant, self._instance = plant, instance
        self._plant_context = plant.CreateDefaultContext()
        self._bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
        self._n = nq
        self.period = float(period)
        q0 = np.zeros(nq) if q0 is None else np.asarray(q0, dtype=float)
        qdot0 = np.zeros(nv) if qdot0 is None else np.asarray(qdot0, dtype=float)
        self._qdot_d = self.DeclareVectorInputPort("qdot_d", nv)
        # State: q_k, the held qdot_d(t_k), and t_k.
        self._q = self.DeclareDiscreteState(q0)
        self._held = self.DeclareDiscreteState(qdot0)
        self._t_k = self.DeclareDiscreteState(1)
        layout = SignalLayout([("qdot_d", nv)])
        self._DeclareSignals(layout, self._CalcSignals, prerequisites={self.xd_ticket()})
        self._state = self.DeclareVectorOutputPort(
            "state", nq + nv, self._CalcState, prerequisites_of_calc={self.time_ticket(), self.xd_ticket()}
        )
        self.DeclareAbstractOutputPort(
            "body_poses",
            lambda: AbstractValue.Make([RigidTransform()] * len(self._bodies)),
            self._CalcBodyPoses,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def SetState(self, context, q, qdot) -> None:
        """Sets the state at the context's time (as MultibodyPlant.SetPositions/SetVelocities would)."""
        context.SetDiscreteState(self._q, np.asarray(q, dtype=float))
        context.SetDiscreteState(self._held, np.asarray(qdot, dtype=float))
        context.SetDiscreteState(self._t_k, [context.get_time()])

    def _CalcSignals(self, context, s):
        s[:] = context.get_discrete_state(self._held).value()

    def _CalcState(self, context, output):
        q = context.get_discrete_state(self._q).value()
        qdot = context.get_discrete_state(self._held).value()
        t_k = context.get_discrete_state(self._t_k).value()[0]
        x = output.get_mutable_value()
        x[: self._n] = q + (context.get_time() - t_k) * qdot
        x[self._n :] = qdot

    def _CalcBodyPoses(self, context, output):
        self._plant.SetPositions(self._plant_context, self._state.Eval(context)[: self._n])
        output.set_value(
            [self._plant.EvalBodyPoseInWorld(self._plant_context, body) for body in self._bodies]
        )

    def _Update(self, context, discrete_state):
        x = self._state.Eval(context)  # q(t_k), reached with the previous qdot_d
        discrete_state.get_mutable_value(self._q)[:] = x[: self._n]
        discrete_state.get_mutable_value(self._held)[:] = self._qdot_d.Eval(context)
        discrete_state.get_mutable_value(self._t_k)[0] = context.get_time()
