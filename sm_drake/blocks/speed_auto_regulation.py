"""Speed auto-regulation (SAA), Section 3 and 7.1.1, eqs. (10)-(15).

Each group of velocity constraints g (the paper's W, workspace speed, and J,
joint speeds) has its own switch and first-order filter:

    u_g = 0 if max_i sigma_g,i(p_dot_d, qdot_d) >= 0 else 1,          (13)
    f_g,k = a f_g,k-1 + (1 - a) u_g,   a = exp(-alpha T),             (15)
    lambda_dot_k = lambda_dot_d * prod_g f_g,k.                       (14)

lambda_dot_k is what the path source integrates at the next tick (Main Loop
line 11 then line 3), so the ``lambda_dot`` port is computed from the state
alone: it does not feed through, and closes the loop p_ref -> ... -> SAA.

What the constraints see (docs/choices.md): ``p_dot_d`` is, by default, the
kinematic controller's command from the tcp extrapolated since the last 5 ms
sample (``p_dot_d_extrapolated``: line 8's own at the sampling tick, without
the sawtooth the held tcp's growing error adds between samples); ``qdot_d``
is the RRS's command before any cap, so the joint-speed group slows lambda
for the command itself while the robot gets it capped at its limits
(``limits.saturate_qdot_d``). The fixed margins (``p_dot_margin``,
``qdot_margin``) are 0 by default.

The tick runs as one compiled kernel (``sm_drake.kernels``) where the groups
are W and J kinds; the numpy code of ``_CalcSignals`` is its reference
(``SM_DRAKE_KERNELS=numpy``).

=======================  ====  =====  ======================================================
port                     size  units  meaning
=======================  ====  =====  ======================================================
in  ``p_dot_d``          3     m/s    kinematic controller's command (extrapolated, above)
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

from sm_drake import kernels
from sm_drake.blocks.filters import first_order_factor
from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.constraints import JointSpeed, SpeedConstraint, WorkspaceSpeed
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    MIN_TICKS_PER_PATH,
    Checker,
    FieldPaths,
    LimitsConfig,
    SpeedAutoRegulationConfig,
)

# The p_dot_d the SAA's group W sees between two sensor samples (SpeedAutoRegulationConfig).
TCP_BETWEEN_SAMPLES = ("extrapolated", "held")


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
        check = Checker("SpeedAutoRegulation")
        check.cut_off("alpha", alpha, period)
        check.positive("lambda_dot_d", lambda_dot_d, "1/s")
        ok = check.finite(f_initial) and 0 <= float(f_initial) <= 1
        check.require("f_initial", f_initial, ok, "a number in [0, 1]")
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
        # The compiled tick (sm_drake.kernels) where the groups are W and J kinds, else the numpy below.
        self._kernel = kernels.Compiled()
        self._kernel_params = None
        if self._kernel is not None:
            self._kernel_params = SaaKernelParams(
                self.constraints, a=self._a, lambda_dot_d=self.lambda_dot_d, num_velocities=num_velocities
            )
            if self._kernel_params is None:
                self._kernel = None

    def _CalcLambdaDot(self, context, output):
        output.SetAtIndex(0, self.LambdaDot(context.get_discrete_state(self._f).value()))

    def LambdaDot(self, f) -> float:
        """lambda_dot_d prod f_g of the state ``f`` (the tick before's filters): the path source's input."""
        return self.lambda_dot_d * float(np.prod(f))

    def _CalcSignals(self, context, s):
        p_dot_d = self._p_dot_d.Eval(context)
        qdot_d = self._qdot_d.Eval(context)
        self.CalcSignals(context.get_discrete_state(self._f).value(), p_dot_d, qdot_d, s)

    def CalcSignals(self, f_prev, p_dot_d, qdot_d, s) -> None:
        """Tick k's signals into ``s`` from the filters' state ``f_prev`` and this tick's commands: the
        block's arithmetic, without a context (the compiled kernel, or its numpy reference)."""
        if self._kernel is not None:
            self._kernel.saa(self._kernel_params, p_dot_d, qdot_d, f_prev, s)
            return
        f_prev = f_prev.tolist()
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

    def NextState(self, f, s) -> None:
        """Stores tick k's filter outputs of ``s`` in the state ``f`` for tick k+1."""
        f[:] = s[self._u_index + 1]

    def _Update(self, context, discrete_state):
        self.NextState(discrete_state.get_mutable_value(self._f), self.signals(context))


def _CheckPathRate(config: SpeedAutoRegulationConfig, period: float, path_span, where: str) -> None:
    """The scenario's rules on the SAA that no argument of the block holds: the path lasts
    ``MIN_TICKS_PER_PATH`` ticks at the desired rate (``path_span``: lambda_end - lambda_start), and
    the p_dot_d the SAA sees between two samples is one it knows."""
    c = Checker()
    lambda_dot_d = config.lambda_dot_d
    if path_span is not None and c.finite(path_span) and path_span > 0 and c.finite(lambda_dot_d):
        c.require(
            f"{where}.lambda_dot_d",
            lambda_dot_d,
            lambda_dot_d * period <= path_span / MIN_TICKS_PER_PATH,
            f"at most {path_span / MIN_TICKS_PER_PATH / period:.4g} 1/s, so that the path from "
            f"path.lambda_start to path.lambda_end lasts {MIN_TICKS_PER_PATH} ticks or more at the "
            "desired rate (the SAA needs them)",
        )
    c.require(
        f"{where}.tcp_between_samples",
        config.tcp_between_samples,
        config.tcp_between_samples in TCP_BETWEEN_SAMPLES,
        '"extrapolated" or "held"',
    )


def SpeedConstraints(
    config: SpeedAutoRegulationConfig, limits: LimitsConfig, qdot_max, where: str = "speed_auto_regulation"
) -> list:
    """The SAA's constraint groups W (the tcp speed, eq. (11)) and J (the joint speeds, eq. (12));
    a bad value raises ScenarioError naming its field (``limits.p_dot_max``, ``<where>.qdot_margin``)."""
    with FieldPaths("limits", margin=f"{where}.p_dot_margin"):
        W = WorkspaceSpeed(limits.p_dot_max, margin=config.p_dot_margin)
    with FieldPaths("limits", margin=f"{where}.qdot_margin"):
        J = JointSpeed(qdot_max, margin=config.qdot_margin)
    return [W, J]


def AddSpeedAutoRegulation(
    builder,
    config: SpeedAutoRegulationConfig,
    limits: LimitsConfig,
    *,
    qdot_max,
    period: float = ALGORITHM_PERIOD_S,
    path_span: float | None = None,
    constraints: Sequence[SpeedConstraint] = (),
    where: str = "speed_auto_regulation",
    name: str = "speed_auto_regulation",
) -> SpeedAutoRegulation:
    """Adds the SAA of ``config`` on the speed limits, checked, named ``name``.

    Args:
        qdot_max: the joint speed limits, one per velocity of the robot
            (:func:`sm_drake.scenario.JointSpeedLimits`), rad/s.
        constraints: more velocity-constraint groups, after W and J.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    with FieldPaths(where):
        block = SpeedAutoRegulation(
            [*SpeedConstraints(config, limits, qdot_max, where), *constraints],
            num_velocities=len(qdot_max),
            lambda_dot_d=config.lambda_dot_d,
            alpha=config.alpha,
            f_initial=config.f_initial,
            period=period,
        )
    _CheckPathRate(config, period, path_span, where)
    return builder.AddNamedSystem(name, block)


def SaaKernelParams(constraints: Sequence, *, a: float, lambda_dot_d: float, num_velocities: int):
    """The SAA kernel's constants, or None if a group is neither a WorkspaceSpeed nor a JointSpeed."""

    if len(constraints) > kernels.MAX_CONSTRAINTS or num_velocities > kernels.MAX_CONSTRAINTS:
        return None
    params = [a, lambda_dot_d, len(constraints), num_velocities]
    for c in constraints:
        if type(c) is WorkspaceSpeed:
            params += [0.0, c._bound]
        elif type(c) is JointSpeed and len(c._bound) == num_velocities and num_velocities > 0:
            params += [1.0, *c._bound]
        else:
            return None
    return np.array(params, dtype=float)
