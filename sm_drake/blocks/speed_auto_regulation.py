"""Speed auto-regulation (SAA), Section 3 and 7.1.1, eqs. (10)-(15).

Each group of velocity constraints g (the paper's W, workspace speed, and J,
joint speeds) has its own switch and first-order filter:

    u_g = 0 if max_i sigma_g,i(p_dot_d, qdot_d) >= 0 else 1,          (13)
    f_g,k = a f_g,k-1 + (1 - a) u_g,   a = exp(-alpha T),             (15)
    lambda_dot_k = lambda_dot_d * prod_g f_g,k.                       (14)

lambda_dot_k is what the path source integrates at the next tick (Main Loop
line 11 then line 3), so the ``lambda_dot`` port is computed from the state
alone: it does not feed through, and closes the loop p_ref -> ... -> SAA.

=======================  ====  =====  ======================================================
port                     size  units  meaning
=======================  ====  =====  ======================================================
in  ``p_dot_d``          3     m/s    kinematic controller's output
in  ``qdot_d``           nv    rad/s  redundancy resolution's output
out ``u_w``              1     1      switch (13) of group W (workspace speed, eq. (11))
out ``f_w``              1     1      its filter output (15)
out ``sigma_w``          1     m/s    the group's largest sigma
out ``u_j``              1     1      switch (13) of group J (joint speeds, eq. (12))
out ``f_j``              1     1      its filter output (15)
out ``sigma_j``          1     rad/s  the group's largest sigma
out ``lambda_dot_next``  1     1/s    lambda_dot_k = lambda_dot_d prod f_g (14), this tick's
out ``lambda_dot``       1     1/s    the same one tick later (state), for the path source
out ``signals``                       u_<g>, f_<g>, sigma_<g> per group g, then lambda_dot_k
=======================  ====  =====  ======================================================
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sm_drake.blocks.filters import first_order_factor
from sm_drake.blocks.path_source import ALGORITHM_PERIOD_S
from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.constraints import SpeedConstraint


class SpeedAutoRegulation(TickSystem):
    """The SAA block.

    Args:
        constraints: the velocity-constraint groups, e.g. ``[WorkspaceSpeed(0.6), JointSpeed(...)]``.
        num_velocities: size of the ``qdot_d`` input.
        lambda_dot_d: the desired motion rate, 1/s (1 rad/s in 7.3 v).
        alpha: filter cut-off alpha_SA, rad/s.
        f_initial: f_g at t = 0 (0: the task starts at rest).
        period: the algorithm period T, s.
    """

    def __init__(
        self,
        constraints: Sequence[SpeedConstraint],
        *,
        num_velocities: int,
        lambda_dot_d: float = 1.0,
        alpha: float = 20.0,
        f_initial: float = 0.0,
        period: float = ALGORITHM_PERIOD_S,
    ):
        super().__init__()
        self.constraints = tuple(constraints)
        names = [c.name.lower() for c in self.constraints]
        if len(set(names)) != len(names):
            raise ValueError(f"SpeedAutoRegulation: group names must differ, got {names}")
        self.lambda_dot_d = float(lambda_dot_d)
        self._a = first_order_factor(alpha, period)
        self._p_dot_d = self.DeclareVectorInputPort("p_dot_d", 3)
        self._qdot_d = self.DeclareVectorInputPort("qdot_d", num_velocities)
        groups = len(self.constraints)
        self._f = self.DeclareDiscreteState(np.full(groups, float(f_initial)))
        fields = []
        for name, c in zip(names, self.constraints, strict=True):
            fields += [(f"u_{name}", None, "1"), (f"f_{name}", None, "1"), (f"sigma_{name}", None, c.unit)]
        fields.append(("lambda_dot", None, "1/s"))
        # The signal lambda_dot_k is the port lambda_dot_next: lambda_dot is the state, one tick later.
        self._DeclareSignals(
            SignalLayout(fields), self._CalcSignals, port_names={"lambda_dot": "lambda_dot_next"}
        )
        self._u_index = np.arange(groups) * 3
        self.DeclareVectorOutputPort(
            "lambda_dot", 1, self._CalcLambdaDot, prerequisites_of_calc={self.xd_ticket()}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)

    def _CalcLambdaDot(self, context, output):
        f = context.get_discrete_state(self._f).value()
        output.SetAtIndex(0, self.lambda_dot_d * float(np.prod(f)))

    def _CalcSignals(self, context, s):
        p_dot_d = self._p_dot_d.Eval(context)
        qdot_d = self._qdot_d.Eval(context)
        f_prev = context.get_discrete_state(self._f).value().tolist()
        scale = self.lambda_dot_d
        for g, constraint in enumerate(self.constraints):
            sigma = float(constraint.sigma(p_dot_d, qdot_d).max())
            u = 0.0 if sigma >= 0.0 else 1.0
            f = self._a * f_prev[g] + (1.0 - self._a) * u
            s[3 * g] = u
            s[3 * g + 1] = f
            s[3 * g + 2] = sigma
            scale *= f
        s[-1] = scale

    def _Update(self, context, discrete_state):
        s = self.signals(context)
        discrete_state.get_mutable_value(self._f)[:] = s[self._u_index + 1]
