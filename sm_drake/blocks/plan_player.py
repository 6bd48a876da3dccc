"""Plays an offline plan's joint velocities to the joint controller, open loop (Section 6).

The plan is the sequence {qdot_d0, qdot_d1, ...} at the command period T_R,
with the positions q_k it implies. At every T_R instant t_k this block outputs
sample k, so the joint controller, which samples its input at the same
instants, receives qdot_d_k exactly when the plan says; after the last sample
it outputs zero (the robot stops). Samples are counted, not looked up by
comparing floating-point times. (Like every held sample here, the count moves
on at t_k itself, so between two instants the port already shows the next
sample; only the instants are read by the joint controller.)

===============  =====  =====  =======================================
port             size   units  meaning
===============  =====  =====  =======================================
out ``qdot_d``   nv     rad/s  the plan's qdot_d of the current sample
out ``q_plan``   nq     rad    the plan's q at that sample
out ``signals``  nv+nq         qdot_d, q_plan
===============  =====  =====  =======================================
"""

from __future__ import annotations

import numpy as np

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.scenario import ROBOT_PERIOD_S


class PlanPlayer(TickSystem):
    """The plan-player block.

    Args:
        q: (N, nq) the plan's positions at its samples.
        qdot_d: (N, nv) the plan's joint velocities, sample k held over [t_k, t_k + T_R).
        period: T_R, s.
    """

    def __init__(self, q, qdot_d, *, period: float = ROBOT_PERIOD_S):
        super().__init__()
        q, qdot_d = np.asarray(q, dtype=float), np.asarray(qdot_d, dtype=float)
        if q.ndim != 2 or qdot_d.ndim != 2 or len(q) != len(qdot_d) or len(q) == 0:
            raise ValueError(f"PlanPlayer: q {q.shape} and qdot_d {qdot_d.shape} must be (N, n) with N >= 1")
        nq, nv = q.shape[1], qdot_d.shape[1]
        self._rows = np.vstack([np.hstack([qdot_d, q]), np.hstack([np.zeros(nv), q[-1]])])
        self.period = float(period)
        self._sample = self.DeclareDiscreteState(1)  # the sample to output now
        layout = SignalLayout([("qdot_d", nv, "rad/s"), ("q_plan", nq, "rad")])
        self._DeclareSignals(layout, self._CalcSignals, prerequisites={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    @property
    def num_samples(self) -> int:
        return len(self._rows) - 1

    def _CalcSignals(self, context, s):
        k = int(context.get_discrete_state(self._sample).value()[0])
        s[:] = self._rows[min(k, len(self._rows) - 1)]

    def _Update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._sample)[0] += 1
