"""Path conditioning (PCA), Section 4, eqs. (16)-(23).

Bends the reference so that it stays in the allowed workspace:

    phi_i = sigma_i(p*_{k-1}) + K_i grad sigma_i(p*_{k-1}) . p*_dot_{k-1}       (17)
    k = sum over phi_i >= 0 of grad sigma_i                                     (21)
    u_PC = -A k / |k| if |k| > 1e-6 else 0,   A = |u_SMp|                        (20)
    f_PC: 2nd-order Butterworth (19) of u_PC (exact ZOH)
    p*_k = p_ref,k + f_PC,k                                                      (18)
    p*_dot_k = (p*_k - p*_{k-1}) / T                                             Main Loop 7

as the appendix's pseudo-code (whose line 6 reads ``-k/|u_SMp|/|k|``; with an
amplitude of 0.15 it can only mean ``-|u_SMp| k/|k|``, see docs/choices.md).

The lower bound (22)-(23) on u+_PC is computed every tick beside the u+_PC
the normalised law implies, u+ = A / |k|.

The tick runs as one compiled kernel (``sm_drake.kernels``) where every
constraint is a set of planes; ``_CalcSignalsNumpy`` is its reference
(``SM_DRAKE_KERNELS=numpy``).

======================  ====  =====  ==================================================
port                    size  units  meaning
======================  ====  =====  ==================================================
in  ``p_ref``           3     m      original reference (path source)
in  ``p_ref_dot``       3     m/s    its rate, for bound (22)
in  ``p_ref_ddot``      3     m/s^2  its acceleration, for bound (22)
out ``p_ref_star``      3     m      modified reference p*_ref (18)
out ``p_ref_star_dot``  3     m/s    its discrete derivative
out ``f_pc``            3     m      the filter output f_PC (19)
out ``f_pc_dot``        3     m/s    its rate
out ``u_pc``            3     m      the switching law u_PC (20)-(21)
out ``sigma``           h     m      per constraint, at p*_{k-1}
out ``phi``             h     m      per constraint (17)
out ``active``          h     1      per constraint: phi >= 0
out ``u_plus``          1     m      u+_PC = A / abs(k)
out ``u_plus_bound``    1     m      its lower bound (22) (infinite: no transversality)
out ``signals``                      all of the above, in this order
======================  ====  =====  ==================================================

sigma and phi are the values this tick's switching law used (at p*_{k-1}).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sm_drake import kernels
from sm_drake.blocks.filters import butterworth2_matrices
from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.constraints import (
    EvaluateAll,
    WorkspaceConstraint,
    WorkspaceEvaluation,
    WorkspacePlanes,
)
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    Canvas,
    Checker,
    FieldPaths,
    Panel,
    PathConditioningConfig,
    Plane,
)
from sm_drake.switching import FollowBound, SlidingBound, SwitchingDirection, min_eigenvalue


class PathConditioning(TickSystem):
    """The PCA block.

    Args:
        constraints: workspace constraints on p*_ref (e.g. ``[WorkspacePlanes.Canvas(...)]``).
        alpha: filter cut-off alpha_PC, rad/s.
        amplitude: |u_SMp|, m (with ``amplitude_bound_factor``, the largest).
        amplitude_bound_factor: 0, the fixed amplitude of the paper; f >= 1,
            u+ = f x its lower bound (22) at the p*_{k-1}, p*dot_{k-1} the
            switching law sees, at most ``amplitude`` (Section 6).
        p_ref_initial: p_ref at t = 0, so that p*_dot starts at 0.
        period: the algorithm period T, s.
    """

    def __init__(
        self,
        constraints: Sequence[WorkspaceConstraint],
        *,
        alpha: float = 20.0,
        amplitude: float = 0.15,
        amplitude_bound_factor: float = 0.0,
        p_ref_initial=(0.0, 0.0, 0.0),
        period: float = ALGORITHM_PERIOD_S,
    ):
        super().__init__()
        check = Checker("PathConditioning")
        check.cut_off("alpha", alpha, period)
        check.positive("amplitude", amplitude, "m")
        check.bound_factor("amplitude_bound_factor", amplitude_bound_factor)
        self.constraints = tuple(constraints)
        self.names = tuple(name for c in self.constraints for name in c.names)
        self.K = np.concatenate([c.K for c in self.constraints]) if self.constraints else np.zeros(0)
        self.alpha = float(alpha)
        self.amplitude = float(amplitude)
        self.amplitude_bound_factor = float(amplitude_bound_factor)
        self.period = float(period)
        self._Ad, self._Bd = butterworth2_matrices(alpha, period)
        # The same filter on [f; f_dot] of all three axes at once: one 6 x 6 and one 6 x 3 product.
        self._A6 = np.kron(self._Ad, np.eye(3))
        self._B6 = np.kron(self._Bd.reshape(2, 1), np.eye(3))
        self._empty = WorkspaceEvaluation(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)))
        self._zero = np.zeros(3)
        self._p_ref = self.DeclareVectorInputPort("p_ref", 3)
        self._p_ref_dot = self.DeclareVectorInputPort("p_ref_dot", 3)
        self._p_ref_ddot = self.DeclareVectorInputPort("p_ref_ddot", 3)
        # State: f_PC, f_PC_dot, p*_{k-1}, p*_dot_{k-1}.
        initial = np.zeros(12)
        initial[6:9] = p_ref_initial
        self._state = self.DeclareDiscreteState(initial)
        h = len(self.names)
        layout = SignalLayout(
            [
                ("p_ref_star", 3, "m"),
                ("p_ref_star_dot", 3, "m/s"),
                ("f_pc", 3, "m"),
                ("f_pc_dot", 3, "m/s"),
                ("u_pc", 3, "m"),
                ("sigma", h, "m"),
                ("phi", h, "m"),
                ("active", h, "1"),
                ("u_plus", None, "m"),
                ("u_plus_bound", None, "m"),
            ]
        )
        self._DeclareSignals(layout, self._CalcSignals)
        self._at = layout.slices
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)
        # The compiled tick (sm_drake.kernels) where every constraint is a set of planes, else the numpy
        # below.
        self._kernel = kernels.Compiled()
        self._kernel_params = None
        if self._kernel is not None:
            self._kernel_params = PcaKernelParams(
                self.constraints,
                alpha=self.alpha,
                amplitude=self.amplitude,
                bound_factor=self.amplitude_bound_factor,
                period=self.period,
                K=self.K,
                A6=self._A6,
                B6=self._B6,
            )
            if self._kernel_params is None:
                self._kernel = None

    def _CalcSignals(self, context, s):
        x = context.get_discrete_state(self._state).value()
        p_ref = self._p_ref.Eval(context)
        if self._kernel is not None:
            # p_ref_dot and p_ref_ddot are read only when a constraint is active (the kernel says so).
            if self._kernel.pca(self._kernel_params, x, p_ref, None, None, s):
                p_ref_dot, p_ref_ddot = self._p_ref_dot.Eval(context), self._p_ref_ddot.Eval(context)
                self._kernel.pca(self._kernel_params, x, p_ref, p_ref_dot, p_ref_ddot, s)
            return
        self._CalcSignalsNumpy(x, p_ref, self._p_ref_dot.Eval(context), self._p_ref_ddot.Eval(context), s)

    def CalcSignals(self, x, p_ref, p_ref_dot, p_ref_ddot, s) -> None:
        """Tick k's signals into ``s`` from the state ``x`` (f_PC, f_PC_dot, p*_{k-1}, p*_dot_{k-1})
        and the path source's tick k: the block's arithmetic, without a context."""
        if self._kernel is not None:
            self._kernel.pca(self._kernel_params, x, p_ref, p_ref_dot, p_ref_ddot, s)
            return
        self._CalcSignalsNumpy(x, p_ref, p_ref_dot, p_ref_ddot, s)

    def _CalcSignalsNumpy(self, x, p_ref, p_ref_dot, p_ref_ddot, s):
        """The numpy reference of the compiled tick."""
        # State and the first signals by index: [f, f_dot, p*_{k-1}, p*_dot_{k-1}] and
        # [p*, p*_dot, f_PC, f_PC_dot] (the layout above).
        p_star_prev, p_star_dot_prev = x[6:9], x[9:12]

        sigma, gradient, hessian = EvaluateAll(self.constraints, p_star_prev, self._empty)
        phi = sigma + self.K * (gradient @ p_star_dot_prev)
        active = phi >= 0.0
        any_active = bool(active.any())
        u, u_plus, bound = self._zero, 0.0, 0.0
        derivatives = (p_ref_dot, p_ref_ddot)
        if any_active:
            u, u_plus = SwitchingDirection(gradient[active].sum(axis=0), self.amplitude, self._zero)
            if self.amplitude_bound_factor:
                G, H, K = gradient[active], hessian[active], self.K[active]
                seen = self._bound(derivatives, p_ref, p_star_prev, p_star_dot_prev, G, H, K)
                u, u_plus = FollowBound(u, u_plus, seen, self.amplitude_bound_factor)
        filtered = self._A6 @ x[0:6]  # f_PC, f_PC_dot (19), exact ZOH
        if any_active:
            filtered += self._B6 @ u
        s[6:12] = filtered
        p_star = s[0:3]
        p_star[:] = p_ref + filtered[0:3]
        p_star_dot = s[3:6]
        p_star_dot[:] = (p_star - p_star_prev) / self.period

        if any_active:
            bound = self._bound(
                derivatives, p_ref, p_star, p_star_dot, gradient[active], hessian[active], self.K[active]
            )
        at = self._at
        s[at["u_pc"]] = u
        s[at["sigma"]] = sigma
        s[at["phi"]] = phi
        s[at["active"]] = active
        s[at["u_plus"]] = u_plus
        s[at["u_plus_bound"]] = bound

    def _bound(self, derivatives, p_ref, p_star, p_star_dot, G, H, K) -> float:
        """The lower bound (22) on u+_PC over the active constraints (``derivatives``: p_ref_dot,
        p_ref_ddot)."""
        a = self.alpha
        p_ref_dot, p_ref_ddot = derivatives
        D = (
            G @ (p_ref + (math.sqrt(2) / a) * p_ref_dot + p_ref_ddot / a**2)
            + (H @ p_ref_dot) @ p_ref_dot / a**2
            - G @ p_star
            - (math.sqrt(2) / a - 1.0 / (a**2 * K)) * (G @ p_star_dot)
        )
        return SlidingBound(D, min_eigenvalue(G @ G.T))

    def NextState(self, x, s) -> None:
        """Stores tick k's ``s`` in the state ``x`` for tick k+1."""
        x[0:6] = s[6:12]  # f_PC, f_PC_dot
        x[6:12] = s[0:6]  # p*, p*_dot

    def _Update(self, context, discrete_state):
        self.NextState(discrete_state.get_mutable_value(self._state), self.signals(context))


def WorkspaceConstraints(
    config: PathConditioningConfig, where: str = "path_conditioning"
) -> list[WorkspaceConstraint]:
    """The constraint objects of the PCA's configuration, in its order; a bad value raises
    ScenarioError naming its field (``<where>.constraints[i].K``)."""
    out = []
    for i, c in enumerate(config.constraints):
        with FieldPaths(f"{where}.constraints[{i}]"):
            if isinstance(c, Canvas):
                out.append(WorkspacePlanes.Canvas(c.y_a, c.y_b, c.z_c, c.z_d, c.K))
            elif isinstance(c, Plane):
                out.append(WorkspacePlanes.Plane(c.name, c.normal, c.offset, c.K))
            elif isinstance(c, Panel):
                out.append(WorkspacePlanes.Panel(c.corner, c.edge_u, c.edge_v, c.margin, c.K, c.name))
            else:  # pragma: no cover - the scenario's types are closed
                raise TypeError(f"unknown path-conditioning constraint {c!r}")
    return out


def AddPathConditioning(
    builder,
    config: PathConditioningConfig,
    *,
    p_ref_initial,
    period: float = ALGORITHM_PERIOD_S,
    constraints: Sequence[WorkspaceConstraint] = (),
    where: str = "path_conditioning",
    name: str = "path_conditioning",
) -> PathConditioning:
    """Adds the PCA of ``config``, checked, named ``name``.

    Args:
        p_ref_initial: p_ref at t = 0 (the path source's), m.
        constraints: more workspace constraints of your own, after the configuration's.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    scenario_constraints = WorkspaceConstraints(config, where)
    with FieldPaths(where):
        block = PathConditioning(
            [*scenario_constraints, *constraints],
            alpha=config.alpha,
            amplitude=config.amplitude,
            amplitude_bound_factor=config.amplitude_bound_factor,
            p_ref_initial=p_ref_initial,
            period=period,
        )
    return builder.AddNamedSystem(name, block)


def PcaKernelParams(constraints: Sequence, *, alpha, amplitude, bound_factor, period, K, A6, B6):
    """The PCA kernel's constants, or None unless every constraint is a WorkspacePlanes (64 at most)."""

    if not all(type(c) is WorkspacePlanes for c in constraints):
        return None
    normals = np.concatenate([c.normals for c in constraints]) if constraints else np.zeros((0, 3))
    offsets = np.concatenate([c.offsets for c in constraints]) if constraints else np.zeros(0)
    if len(offsets) > 64:  # the kernel's own limit
        return None
    head = [alpha, amplitude, bound_factor, period, len(offsets)]
    return np.concatenate([head, normals.ravel(), offsets, K, np.ravel(A6), np.ravel(B6)]).astype(float)
