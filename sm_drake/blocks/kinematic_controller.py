"""Kinematic controller, Section 2.2 and Main Loop line 8.

A two-degree-of-freedom position loop: feedforward of the modified
reference's rate plus a proportional correction (C_p = K_p, 7.3 iii):

    p_dot_d = p*_dot_ref + K_p (p*_ref - l(q)).

Its ``signals`` keep no state (C_p = K_p is static): they are computed within
the tick from this tick's p*_ref and the sampled q, as line 8 prints them.

Between two 5 ms sensor samples the held l(q) stands still while the robot
moves on, so p*_ref - l(q) grows by the tcp's speed times the sample's age
(2.75 mm at 0.55 m/s after 4.5 ms) and p_dot_d carries a sawtooth of K_p
times that (0.055 m/s, 9 % of the speed limit) that is the age of the
reading, not a tracking error. The port ``p_dot_d_extrapolated`` is p_dot_d
with the tcp moved on at its sampled velocity for the time tau since the
reading came,

    p_dot_d_extrapolated = p*_dot_ref + K_p (p*_ref - l(q_k) - tau J(q_k) qdot_k)
                         = p_dot_d - K_p tau p_dot,

equal to p_dot_d at the sampling tick (tau = 0), where the joint controller
samples the command; it is what the SAA's workspace-speed constraint sees by
default (``speed_auto_regulation.tcp_between_samples``, docs/choices.md).
Offline the robot is an integrator at the sampled velocity and the
extrapolation is exact. tau counts the ticks since the last sampling tick
(the sensors sample every T_R / T ticks from t = 0, as
:class:`~sm_drake.blocks.sensor_hold.SensorHold` does), from the context's
time rounded to a whole tick: no state, no update. (With the sensors'
``latency_ticks = 1`` a reading is one tick older than tau says.)

===========================  ====  =====  =================================================
port                         size  units  meaning
===========================  ====  =====  =================================================
in  ``p_ref_star``           3     m      modified reference (PCA)
in  ``p_ref_star_dot``       3     m/s    its rate (PCA)
in  ``q``                    nq    rad    sampled joint positions
in  ``qdot``                 nv    rad/s  sampled joint velocities
out ``p``                    3     m      the tcp l(q) at the sampled q
out ``e_p``                  3     m      tracking error p*_ref - p
out ``p_dot_d``              3     m/s    desired workspace velocity
out ``p_dot_d_sat``          3     m/s    the same, its norm capped at p_dot_max (if given)
out ``p_dot``                3     m/s    the tcp's velocity J(q) qdot at the sampled state
out ``signals``              15           all of the above, in this order
out ``p_dot_d_extrapolated`` 3     m/s    p_dot_d - K_p tau p_dot (not in ``signals``)
===========================  ====  =====  =================================================
"""

from __future__ import annotations

import numpy as np

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    ROBOT_PERIOD_S,
    Checker,
    FieldPaths,
    KinematicControllerConfig,
    ticks_per_sample,
)


class KinematicController(TickSystem):
    """The kinematic controller block.

    Args:
        kinematics: the robot's kinematics (this block sets its positions).
        K_p: position gain, 1/s: a scalar or one per coordinate.
        p_dot_max: if given, ``p_dot_d_sat`` is p_dot_d scaled down to this norm, m/s
            (Section 6: saturate p_dot_d before the redundancy resolution).
        period: the algorithm period T, s.
        sample_period: the sensors' sampling period T_R, s (a whole multiple of T).
    """

    def __init__(
        self,
        kinematics: RobotKinematics,
        *,
        K_p=20.0,
        p_dot_max: float | None = None,
        period: float = ALGORITHM_PERIOD_S,
        sample_period: float = ROBOT_PERIOD_S,
    ):
        super().__init__()
        check = Checker("KinematicController")
        if np.ndim(K_p) == 0:
            check.positive("K_p", K_p, "1/s")
        else:
            check.vector("K_p", K_p, 3, "1/s")
            for i, value in enumerate(np.asarray(K_p, dtype=float)):
                check.positive(f"K_p[{i}]", value, "1/s")
        self._period = float(period)
        self._ticks_per_sample = ticks_per_sample(sample_period, period)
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
        self.DeclareVectorOutputPort(
            "p_dot_d_extrapolated",
            3,
            self._CalcExtrapolated,
            prerequisites_of_calc={self.time_ticket(), self.all_input_ports_ticket()},
        )

    def _CalcSignals(self, context, s):
        p_ref_star, p_ref_star_dot = self._p_ref_star.Eval(context), self._p_ref_star_dot.Eval(context)
        self.CalcSignals(p_ref_star, p_ref_star_dot, self._q.Eval(context), self._qdot.Eval(context), s)

    def CalcSignals(self, p_ref_star, p_ref_star_dot, q, qdot, s) -> None:
        """Tick k's signals into ``s`` from the PCA's p*_ref, p*_dot_ref and the sampled (q, qdot): the
        block's arithmetic, without a context."""
        kinematics = self._kinematics
        kinematics.set_state(q, qdot)  # a held sample is not computed again (RobotKinematics memos it)
        p = kinematics.tcp_position()
        e_p = p_ref_star - p
        s[0:3] = p
        s[3:6] = e_p
        p_dot_d = p_ref_star_dot + self.K_p * e_p
        s[6:9] = p_dot_d
        speed = float(np.sqrt(p_dot_d @ p_dot_d))
        if self.p_dot_max is not None and speed > self.p_dot_max:
            p_dot_d = p_dot_d * (self.p_dot_max / speed)  # Section 6's remedy: same direction, capped
        s[9:12] = p_dot_d
        s[12:15] = kinematics.tcp_velocity()

    def _CalcExtrapolated(self, context, output):
        tick = round(context.get_time() / self._period)
        output.SetFromVector(self.Extrapolated(self.signals(context), tick))

    def Extrapolated(self, s, tick: int) -> np.ndarray:
        """p_dot_d_extrapolated at tick ``tick`` from its signals ``s``: p_dot_d - K_p tau p_dot."""
        tau = (tick % self._ticks_per_sample) * self._period
        return s[6:9] - self.K_p * (tau * s[12:15])


def AddKinematicController(
    builder,
    config: KinematicControllerConfig,
    kinematics: RobotKinematics,
    *,
    p_dot_max: float | None = None,
    period: float = ALGORITHM_PERIOD_S,
    sample_period: float = ROBOT_PERIOD_S,
    where: str = "kinematic_controller",
    name: str = "kinematic_controller",
) -> KinematicController:
    """Adds the kinematic controller of ``config``, checked, named ``name``.

    ``p_dot_max``: cap ``p_dot_d_sat`` at this speed (``limits.saturate_commands``), m/s;
    ``period``, ``sample_period``: the algorithm's T and the sensors' T_R, s.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    with FieldPaths(where):
        block = KinematicController(
            kinematics, K_p=config.K_p, p_dot_max=p_dot_max, period=period, sample_period=sample_period
        )
    return builder.AddNamedSystem(name, block)
