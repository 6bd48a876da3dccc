"""Kinematic controller, Section 2.2 and Main Loop line 8.

A two-degree-of-freedom position loop: feedforward of the modified
reference's rate plus a proportional correction (C_p = K_p, 7.3 iii):

    p_dot_d = p*_dot_ref + K_p (p*_ref - p),

with p the tcp. The sensors are sampled every T_R = 5 ms and the loop runs
every T = 0.5 ms, so between two samples there are two readings of p:

- ``tcp_between_samples="held"``: p = l(q) at the held sample, as line 8
  prints it. Between samples the tcp moves on while its reading stands
  still, so p*_ref - p grows by the tcp's speed times the time since the
  sample (2.75 mm at 0.55 m/s after 4.5 ms) and p_dot_d carries a sawtooth
  of K_p times that (0.055 m/s, 9 % of the speed limit) that is the
  sample's age, not a tracking error (docs/choices.md);
- ``"extrapolated"``: p = l(q_k) + tau J(q_k) qdot_k, the sampled tcp moved
  on at its sampled velocity for the time tau since the reading q_k, qdot_k
  arrived (0 at the sampling tick itself, so the joint controller's sample
  of p_dot_d and qdot_d is the same). Offline the robot is an integrator
  at the sampled velocity and the extrapolation is exact.

A new reading is one that differs from the last one seen (the block keeps
it, with the ticks since it came; a robot at rest reads the same and needs
no extrapolation), so nothing here depends on when the sensors sample. With
``"held"`` the block keeps no state.

The ``p`` and ``e_p`` outputs are always the held sample's l(q) and
p*_ref - l(q) (the error the paper plots and the spray gun and the summary
use); ``p_dot`` is J(q) qdot at the sample, so p_dot_d = p*_dot_ref +
K_p (e_p - tau p_dot) between samples when extrapolated.

======================  ====  =====  =================================================
port                    size  units  meaning
======================  ====  =====  =================================================
in  ``p_ref_star``      3     m      modified reference (PCA)
in  ``p_ref_star_dot``  3     m/s    its rate (PCA)
in  ``q``               nq    rad    sampled joint positions
in  ``qdot``            nv    rad/s  sampled joint velocities
out ``p``               3     m      the tcp l(q) at the sampled q
out ``e_p``             3     m      tracking error p*_ref - p
out ``p_dot_d``         3     m/s    desired workspace velocity
out ``p_dot_d_sat``     3     m/s    the same, its norm capped at p_dot_max (if given)
out ``p_dot``           3     m/s    the tcp's velocity J(q) qdot at the sampled state
out ``signals``         15           all of the above, in this order
======================  ====  =====  =================================================
"""

from __future__ import annotations

import numpy as np

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.scenario import ALGORITHM_PERIOD_S, Checker, KinematicControllerConfig

TCP_BETWEEN_SAMPLES = ("held", "extrapolated")


class KinematicController(TickSystem):
    """The kinematic controller block.

    Args:
        kinematics: the robot's kinematics (this block sets its positions).
        K_p: position gain, 1/s: a scalar or one per coordinate.
        p_dot_max: if given, ``p_dot_d_sat`` is p_dot_d scaled down to this norm, m/s
            (Section 6: saturate p_dot_d before the redundancy resolution).
        tcp_between_samples: ``"held"`` (the sampled l(q), line 8 as printed) or
            ``"extrapolated"`` (moved on at the sampled tcp velocity since the reading came).
        period: the algorithm period T, s (the extrapolation's time step).
    """

    def __init__(
        self,
        kinematics: RobotKinematics,
        *,
        K_p=20.0,
        p_dot_max: float | None = None,
        tcp_between_samples: str = "held",
        period: float = ALGORITHM_PERIOD_S,
    ):
        super().__init__()
        if tcp_between_samples not in TCP_BETWEEN_SAMPLES:
            raise ValueError(
                f"KinematicController: tcp_between_samples must be held or extrapolated, "
                f"got {tcp_between_samples!r}"
            )
        self.tcp_between_samples = tcp_between_samples
        self._period = float(period)
        self._kinematics = kinematics
        self.p_dot_max = p_dot_max
        self.K_p = np.broadcast_to(np.asarray(K_p, dtype=float), (3,)).copy()
        self._p_ref_star = self.DeclareVectorInputPort("p_ref_star", 3)
        self._p_ref_star_dot = self.DeclareVectorInputPort("p_ref_star_dot", 3)
        self._q = self.DeclareVectorInputPort("q", kinematics.num_positions)
        self._qdot = self.DeclareVectorInputPort("qdot", kinematics.num_velocities)
        self._DeclareSignals(
            SignalLayout(
                [
                    ("p", 3, "m"),
                    ("e_p", 3, "m"),
                    ("p_dot_d", 3, "m/s"),
                    ("p_dot_d_sat", 3, "m/s"),
                    ("p_dot", 3, "m/s"),
                ]
            ),
            self._CalcSignals,
        )
        if tcp_between_samples == "extrapolated":
            # [ticks since the last new reading (-1: none yet), that reading's q, qdot].
            nq, nv = kinematics.num_positions, kinematics.num_velocities
            self._reading = self.DeclareDiscreteState(np.concatenate([[-1.0], np.zeros(nq + nv)]))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _Ticks(self, context, reading: np.ndarray) -> float:
        """Ticks since ``reading`` came: 0 if it differs from the last one kept (or none is)."""
        state = context.get_discrete_state(self._reading).value()
        new = state[0] < 0 or not np.array_equal(state[1:], reading)
        return 0.0 if new else state[0] + 1.0

    def _Update(self, context, discrete_state):
        reading = np.concatenate([self._q.Eval(context), self._qdot.Eval(context)])
        state = discrete_state.get_mutable_value(self._reading)
        state[0] = self._Ticks(context, reading)
        state[1:] = reading

    def _CalcSignals(self, context, s):
        q = self._q.Eval(context)
        qdot = self._qdot.Eval(context)
        kinematics = self._kinematics
        kinematics.set_state(q, qdot)  # a held sample is not computed again (RobotKinematics memos it)
        p = kinematics.tcp_position()
        e_p = self._p_ref_star.Eval(context) - p
        s[0:3] = p
        s[3:6] = e_p
        p_dot = kinematics.tcp_velocity()
        if self.tcp_between_samples == "extrapolated":
            ticks = self._Ticks(context, np.concatenate([q, qdot]))
            correction = e_p - (ticks * self._period) * p_dot  # p*_ref - (p + tau p_dot)
        else:
            correction = e_p
        p_dot_d = self._p_ref_star_dot.Eval(context) + self.K_p * correction
        s[6:9] = p_dot_d
        speed = float(np.sqrt(p_dot_d @ p_dot_d))
        if self.p_dot_max is not None and speed > self.p_dot_max:
            p_dot_d = p_dot_d * (self.p_dot_max / speed)  # Section 6's remedy: same direction, capped
        s[9:12] = p_dot_d
        s[12:15] = p_dot


def CheckKinematicControllerConfig(config: KinematicControllerConfig, where: str = "kinematic_controller"):
    """The controller's gain C_p = K_p (7.3 iii) and its reading of the tcp between samples."""
    c = Checker()
    c.positive(f"{where}.K_p", config.K_p, "1/s")
    c.require(
        f"{where}.tcp_between_samples",
        config.tcp_between_samples,
        config.tcp_between_samples in TCP_BETWEEN_SAMPLES,
        '"extrapolated" or "held"',
    )


def AddKinematicController(
    builder,
    config: KinematicControllerConfig,
    kinematics: RobotKinematics,
    *,
    p_dot_max: float | None = None,
    period: float = ALGORITHM_PERIOD_S,
    where: str = "kinematic_controller",
    name: str = "kinematic_controller",
) -> KinematicController:
    """Adds the kinematic controller of ``config``, checked, named ``name``.

    ``p_dot_max``: cap ``p_dot_d_sat`` at this speed (``limits.saturate_commands``), m/s;
    ``period``: the algorithm period T, s.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    CheckKinematicControllerConfig(config, where)
    block = KinematicController(
        kinematics,
        K_p=config.K_p,
        p_dot_max=p_dot_max,
        tcp_between_samples=config.tcp_between_samples,
        period=period,
    )
    return builder.AddNamedSystem(name, block)
