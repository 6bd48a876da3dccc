"""Joint controller, Section 7.3 (i): a velocity loop through inverse dynamics.

Every T_R = 5 ms it samples qdot_d and the robot's state and computes

    qdd_d = K_dj (qdot_d - qdot),   tau = M(q) qdd_d + C(q, qdot) qdot - tau_g(q) + D qdot,

the inverse dynamics of its own model of the robot (rotor inertia and joint
damping included). tau is held until the next sample (zero-order hold), so
the plant sees the torque computed at t_k from t_k on: no extra delay.

===============  =====  ==========  =======================================
port             size   units       meaning
===============  =====  ==========  =======================================
in  ``qdot_d``   nv     rad/s       desired joint velocities
in  ``state``    nq+nv  rad, rad/s  the robot's state [q; qdot]
out ``qdot_d``   nv     rad/s       qdot_d at the last sample
out ``qdd_d``    nv     rad/s^2     K_dj (qdot_d - qdot) at the last sample
out ``tau``      nv     N m         joint torques, held between samples
out ``signals``  3 nv               all of the above, in this order
===============  =====  ==========  =======================================
"""

from __future__ import annotations

from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, MultibodyForces, SpatialInertia

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.scenario import ROBOT_PERIOD_S, Checker, FieldPaths, JointControllerConfig, PerturbationConfig


class JointController(TickSystem):
    """The joint controller block.

    Args:
        plant: the controller's model of the robot, finalized (it may differ
            from the simulated robot).
        instance: the robot's model instance in ``plant``.
        K_dj: velocity gain, 1/s.
        gain_error: the controller's gain error, a fraction > -1: it applies K_dj (1 + gain_error).
        period: T_R, s.
        mass_scales: the controller's model error: one factor per body of the
            robot (in the model's order) on its mass and inertia; empty: none.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        instance: ModelInstanceIndex,
        *,
        K_dj: float = 100.0,
        gain_error: float = 0.0,
        period: float = ROBOT_PERIOD_S,
        mass_scales=(),
    ):
        super().__init__()
        check = Checker("JointController")
        check.positive("K_dj", K_dj, "1/s")
        ok = check.finite(gain_error) and float(gain_error) > -1
        check.require("gain_error", gain_error, ok, "a fraction > -1")
        check.positive("period", period, "s")
        for i, value in enumerate(mass_scales):
            check.positive(f"mass_scales[{i}]", value, "1")
        self.plant = plant  # the controller's model (its context refers to it: keep it alive)
        self.instance = instance
        self._context = plant.CreateDefaultContext()
        bodies = plant.GetBodyIndices(instance)
        check.require(
            "mass_scales",
            mass_scales,
            len(mass_scales) in (0, len(bodies)),
            f"none, or one factor per body of the robot ({len(bodies)})",
        )
        # A model error: each body's mass and inertia off by its factor (rotors unchanged).
        for index, scale in zip(bodies, mass_scales, strict=False):
            body = plant.get_body(index)
            M = body.CalcSpatialInertiaInBodyFrame(self._context)
            if M.get_mass() > 0 and scale != 1.0:
                body.SetSpatialInertiaInBodyFrame(
                    self._context, SpatialInertia(M.get_mass() * scale, M.get_com(), M.get_unit_inertia())
                )
        self._forces = MultibodyForces(plant)
        self.K_dj = float(K_dj) * (1.0 + float(gain_error))
        nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
        if (nq, nv) != (plant.num_positions(), plant.num_velocities()):
            raise ValueError("JointController: the model plant must hold only the robot")
        self._nq, self._nv = nq, nv
        self._qdot_d = self.DeclareVectorInputPort("qdot_d", nv)
        self._state_in = self.DeclareVectorInputPort("state", nq + nv)
        # State: the sample [qdot_d, qdd_d, tau] of the last T_R instant.
        self._held = self.DeclareDiscreteState(3 * nv)
        layout = SignalLayout([("qdot_d", nv, "rad/s"), ("qdd_d", nv, "rad/s^2"), ("tau", nv, "N m")])
        self._DeclareSignals(layout, self._CalcSignals, prerequisites={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _CalcSignals(self, context, s):
        s[:] = context.get_discrete_state(self._held).value()

    def _Update(self, context, discrete_state):
        qdot_d = self._qdot_d.Eval(context)
        x = self._state_in.Eval(context)
        q, qdot = x[: self._nq], x[self._nq :]
        qdd_d = self.K_dj * (qdot_d - qdot)
        plant, model = self.plant, self._context
        plant.SetPositions(model, q)
        plant.SetVelocities(model, qdot)
        plant.CalcForceElementsContribution(model, self._forces)  # gravity and damping
        tau = plant.CalcInverseDynamics(model, qdd_d, self._forces)
        nv = self._nv
        held = discrete_state.get_mutable_value(self._held)
        held[:nv] = qdot_d
        held[nv : 2 * nv] = qdd_d
        held[2 * nv :] = tau


def AddJointController(
    builder,
    config: JointControllerConfig,
    plant: MultibodyPlant,
    instance: ModelInstanceIndex,
    *,
    perturbation: PerturbationConfig | None = None,
    where: str = "joint_controller",
    name: str = "joint_controller",
) -> JointController:
    """Adds the joint controller of ``config``, checked, named ``name``.

    ``plant`` is the controller's own model of the robot (finalized, the robot
    alone); ``perturbation`` its errors (mass scales, a gain error; default: none).

    Raises:
        ScenarioError: a field of ``config`` or ``perturbation`` is wrong; the message names it.
    """
    perturbation = perturbation or PerturbationConfig()
    with FieldPaths(where, gain_error="perturbation.gain_error", mass_scales="perturbation.mass_scales"):
        block = JointController(
            plant,
            instance,
            K_dj=config.K_dj,
            gain_error=perturbation.gain_error,
            period=config.period,
            mass_scales=perturbation.mass_scales,
        )
    return builder.AddNamedSystem(name, block)
