"""Redundancy resolution with the sliding-mode supervisor, Section 5, eqs. (5), (24)-(31).

    qdot_d = J+ p_dot_d + B b,   b = b_c + f_RR                           (5), (26)
    phi_i = sigma_i(q) + K_i grad sigma_i(q) . qdot                       (25)
    u_RR = -A B^T k / |B^T k|,   k = sum over phi_i >= 0 of grad sigma_i   (28)-(29)
    f_RR' = -alpha f_RR + alpha u_RR                                       (27)

with A = |u_SMb| (the pseudo-code's line 7 read as ``-|u_SMb| k/|k|``, as for
the PCA). By default qdot in phi is the previous tick's command qdot_d, the
kinematic framework (qdot = qdot_d) in which Section 5.1 derives the RRS; the
Main Loop's sampled qdot (``phi_velocity="measured"``) puts the joint
controller and the 5 ms hold inside the sliding loop, which then rings
(docs/choices.md).

The filter is kept in joint space, not in the coordinates of a null-space
basis B: an SVD's basis of a 2-D null space is arbitrary up to a rotation and
may jump between ticks, and a state kept in its coordinates would jump with
it. With the projector N = I - J+ J (N = B B^T for every orthonormal B):

    B u_RR = -A N k / |N k|,
    g_k = N_k (a g_{k-1}) + (1 - a) B u_RR,   a = exp(-alpha T),
    qdot_d = J+ p_dot_d + g_k + N b_c,

where g = B f_RR. Projecting the previous state onto the current null space
is what a basis carried continuously from tick to tick does (to first order
in the step); nothing depends on which basis an SVD returns.

The lower bound (30)-(31) on u+_RR is computed every tick, with J+ where
(31) prints J^T (docs/choices.md).

The tick runs as one compiled kernel (``sm_drake.kernels``), and so does what
it derives from a new sensor sample (the kinematics, J+, N and the
constraints) where the robot's joints and the constraints allow it; the numpy
code here is their reference (``SM_DRAKE_KERNELS=numpy``).

====================  ====  ===========  ================================================================
port                  size  units        meaning
====================  ====  ===========  ================================================================
in  ``p_dot_d``       3     m/s          kinematic controller's output
in  ``q``             nq    rad          sampled joint positions
in  ``qdot``          nv    rad/s        sampled joint velocities
out ``qdot_d``        nv    rad/s        desired joint velocities (5) (0 for non-task joints)
out ``sigma``         h     m, 1 or rad  per constraint (a plane, a joint range, the cone)
out ``phi``           h     m, 1 or rad  per constraint (25)
out ``active``        h     1            per constraint: phi >= 0
out ``u_rr``          n     rad/s        B u_RR (28)-(29) over the task joints
out ``f_rr``          n     rad/s        g = B f_RR (27) over the task joints
out ``u_plus``        1     rad/s        u+_RR = A / abs(B^T k) (or following its bound)
out ``u_plus_bound``  1     rad/s        its lower bound (30) (infinite: no transversality)
out ``points``        3k    m            p_1..p_k at the sampled q, x y z each
out ``sigma_min``     1     m/rad        J's smallest singular value
out ``qdot_d_sat``    nv    rad/s        what the robot is sent: qdot_d scaled within qdot_max (if given)
out ``signals``                          all of the above, in this order
====================  ====  ===========  ================================================================

sigma and phi are per constraint; u_rr (= B u_RR) and f_rr (= g) are over the
n task joints. The state is g and the previous tick's qdot_d (for
``phi_velocity="commanded"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sm_drake import kernels
from sm_drake.blocks.filters import first_order_factor
from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.constraints import (
    ConfigurationConstraint,
    ConfigurationEvaluation,
    EvaluateAll,
    JointLimits,
    JointSpeedLimitArray,
    PointPlanes,
    SigmaAlong,
    ToolCone,
)
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.null_space import damped_pseudo_inverse_and_projector
from sm_drake.scenario import (
    ALGORITHM_PERIOD_S,
    Checker,
    FieldPaths,
    JointRange,
    PointPlane,
    RedundancyResolutionConfig,
    ToolOrientation,
    Walls,
)
from sm_drake.switching import FollowBound, SlidingBound, SwitchingDirection, min_eigenvalue

# The joint velocity in phi (25): the previous tick's command, or the sampled one.
PHI_VELOCITIES = ("commanded", "measured")


class RedundancyResolution(TickSystem):
    """The RRS block with its supervisor.

    Args:
        kinematics: the robot's kinematics (this block sets its state).
        constraints: C-space constraints (``PointPlanes``, ``JointLimits``, ``ToolCone``, ...).
        alpha: filter cut-off alpha_RR, rad/s.
        amplitude: |u_SMb|, rad/s (with ``amplitude_bound_factor``, the largest).
        amplitude_bound_factor: 0, the fixed amplitude of the paper; f >= 1,
            u+ = f x its lower bound (30) each tick, at most ``amplitude``
            (Section 6: "as close as possible to their lower bounds").
        singular_threshold: the smallest singular value of J below which J+
            is damped, m/rad (0 never damps).
        max_damping: the damping at a singular configuration, m/rad.
        qdot_max: if given (nv,), ``qdot_d_sat`` is qdot_d scaled down uniformly
            until no joint exceeds its limit, rad/s (Section 6: saturate qdot_d
            before the joint controllers).
        phi_velocity: the joint velocity in phi (25): ``"commanded"``, the
            previous tick's qdot_d, the kinematic framework of 5.1
            (qdot = qdot_d), which keeps the robot's dynamics out of the
            sliding loop; or ``"measured"``, the sampled qdot, as the Main
            Loop's RRS(q, qdot) reads literally (docs/choices.md).
        period: the algorithm period T, s.
    """

    def __init__(
        self,
        kinematics: RobotKinematics,
        constraints: Sequence[ConfigurationConstraint],
        *,
        alpha: float = 20.0,
        amplitude: float = 5.0,
        amplitude_bound_factor: float = 0.0,
        phi_velocity: str = "commanded",
        singular_threshold: float = 0.02,
        max_damping: float = 0.05,
        qdot_max=None,
        period: float = ALGORITHM_PERIOD_S,
    ):
        super().__init__()
        check = Checker("RedundancyResolution")
        check.cut_off("alpha", alpha, period)
        check.positive("amplitude", amplitude, "rad/s")
        check.bound_factor("amplitude_bound_factor", amplitude_bound_factor)
        check.at_least("singular_threshold", singular_threshold, 0, "a number >= 0 (m/rad)")
        check.positive("max_damping", max_damping, "m/rad")
        check.require(
            "phi_velocity", phi_velocity, phi_velocity in PHI_VELOCITIES, '"commanded" or "measured"'
        )
        nv = kinematics.num_velocities
        self._qdot_max = None if qdot_max is None else JointSpeedLimitArray(check, qdot_max, nv)
        self.singular_threshold = float(singular_threshold)
        self.max_damping = float(max_damping)
        self.phi_velocity = phi_velocity
        self._kinematics = kinematics
        self.constraints = tuple(constraints)
        self.names = tuple(name for c in self.constraints for name in c.names)
        self.K = np.concatenate([c.K for c in self.constraints]) if self.constraints else np.zeros(0)
        self.alpha = float(alpha)
        self.amplitude = float(amplitude)
        self.amplitude_bound_factor = float(amplitude_bound_factor)
        self._a = first_order_factor(alpha, period)
        n = kinematics.n
        self._zero = np.zeros(n)
        self._empty = ConfigurationEvaluation(np.zeros(0), np.zeros((0, n)), np.zeros(0))
        nq, nv = kinematics.num_positions, kinematics.num_velocities
        self._task = kinematics.task_velocity_indices
        self._p_dot_d = self.DeclareVectorInputPort("p_dot_d", 3)
        self._q = self.DeclareVectorInputPort("q", nq)
        self._qdot = self.DeclareVectorInputPort("qdot", nv)
        # State: g = B f_RR and the previous qdot_d over the task joints.
        self._state = self.DeclareDiscreteState(2 * n)
        h = len(self.names)
        layout = SignalLayout(
            [
                ("qdot_d", nv, "rad/s"),
                ("sigma", h, "m, 1 or rad"),  # per constraint: a plane, a joint range, the cone
                ("phi", h, "m, 1 or rad"),
                ("active", h, "1"),
                ("u_rr", n, "rad/s"),
                ("f_rr", n, "rad/s"),
                ("u_plus", None, "rad/s"),
                ("u_plus_bound", None, "rad/s"),
                ("points", 3 * kinematics.k, "m"),
                ("sigma_min", None, "m/rad"),
                ("qdot_d_sat", nv, "rad/s"),
            ]
        )
        self._DeclareSignals(layout, self._CalcSignals)
        self._at = layout.slices
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)
        # A memo, not state: J+, N and the constraints are a pure function of
        # the sampled (q, qdot), which the sensors hold for 10 ticks.
        self._sample = None
        self._sample_version = None  # the kinematics' state version the memo is for
        self._switch = None  # the switching law's values for the current sample ("measured")
        self._switch_key = None
        self._by_active = {}  # active set -> what _switching derives from it, for the current sample
        # 1 / (alpha K) - 1 of bound (30), per constraint.
        self._rate_factor = 1.0 / (self.alpha * self.K) - 1.0
        # The compiled tick (sm_drake.kernels) on the sample's arrays packed in one vector, or None: the
        # numpy below.
        self._kernel = kernels.Compiled() if h <= kernels.MAX_CONSTRAINTS else None
        self._packed = None
        self._kernel_params = kernels.RrsParams(
            n=n,
            nv=nv,
            h=h,
            k=kinematics.k,
            alpha=self.alpha,
            amplitude=self.amplitude,
            bound_factor=self.amplitude_bound_factor,
            a=self._a,
            measured=phi_velocity == "measured",
            qdot_max=self._qdot_max,
            K=self.K,
            task=self._task,
        )
        self._sample_params = (
            None
            if self._kernel is None
            else RrsSampleKernelParams(
                kinematics, self.constraints, threshold=self.singular_threshold, max_damping=self.max_damping
            )
        )
        self._sample_size = kernels.RrsSampleSize(n, h, kinematics.k)

    def _at_sample(self, q, qdot):
        """J+, N and the constraints at the sampled (q, qdot): recomputed once per sample."""
        kin = self._kinematics
        kin.set_state(q, qdot)  # nothing to do for a held sample
        if kin.version == self._sample_version:
            return self._sample
        self._by_active = {}  # derived from the previous sample, whichever path computes this one
        if self._sample_params is not None:
            packed = np.empty(self._sample_size)
            if not self._kernel.rrs_sample(
                self._sample_params, kin._compiled("compiled"), kin._q, kin._v_task, packed
            ):
                self._sample = self._packed = packed
                self._sample_version = kin.version
                return self._sample
            # J is rank-deficient: the numpy reference below takes the sample.
        J_pinv, N, sigma_min = damped_pseudo_inverse_and_projector(
            kin.tcp_jacobian(), self.singular_threshold, self.max_damping
        )
        sigma, gradient, curvature = EvaluateAll(self.constraints, kin, self._empty)
        self._sample = (J_pinv, N, sigma, gradient, curvature, kin.point_positions().ravel(), sigma_min)
        if self._kernel is not None:
            parts = (J_pinv.ravel(), N.ravel(), sigma, gradient.ravel(), curvature, self._sample[5])
            self._packed = np.concatenate([*parts, [sigma_min]])
        self._sample_version = kin.version
        return self._sample

    def _switching(self, sample, velocity):
        """phi, the active set, B u_RR and the p_dot_d-free part of bound (30) for one velocity."""
        _, N, sigma, gradient, curvature, _, _ = sample
        sigma_dot = gradient @ velocity
        phi = sigma + self.K * sigma_dot
        active = phi >= 0.0
        if not active.any():
            return phi, active, self._zero, 0.0, None, None, None
        # What depends on the sample and the active set only, once per set and sample (the set
        # seldom changes within a sample's 10 ticks).
        key = active.tobytes()
        memo = self._by_active.get(key)
        if memo is None:
            G = gradient[active]
            # B u_RR, eqs. (28)-(29), with |u_SMb| = u+ |B^T k| (N k = B B^T k, |N k| = |B^T k|).
            u, u_plus = SwitchingDirection(N @ G.sum(axis=0), self.amplitude, self._zero)
            memo = self._by_active[key] = (
                G,
                u,
                u_plus,
                self._rate_factor[active],
                curvature[active] / self.alpha,
                min_eigenvalue(G @ N @ G.T),
            )
        G, u, u_plus, rate_factor, curvature_term, eig_min = memo
        F_static = rate_factor * sigma_dot[active] + curvature_term
        return phi, active, u, u_plus, G, F_static, eig_min

    def _CalcSignals(self, context, s):
        q = self._q.Eval(context)
        qdot = self._qdot.Eval(context)
        p_dot_d = self._p_dot_d.Eval(context)
        self.CalcSignals(context.get_discrete_state(self._state).value(), p_dot_d, q, qdot, s)

    def CalcSignals(self, state, p_dot_d, q, qdot, s) -> None:
        """Tick k's signals into ``s`` from the state (g, the previous command over the task joints),
        the kinematic controller's p_dot_d and the sampled (q, qdot): the block's arithmetic, without
        a context (the compiled kernel, or its numpy reference)."""
        sample = self._at_sample(q, qdot)
        if self._kernel is not None:
            if not self._kernel.rrs(self._kernel_params, self._packed, state, p_dot_d, qdot, s):
                return
            # More constraints active than the kernel takes: the numpy reference takes the tick.
            if sample is self._packed:
                n, h, k = self._kinematics.n, len(self.names), self._kinematics.k
                sample = self._sample = kernels.UnpackRrsSample(self._packed, n, h, k)
        J_pinv, N, sigma, _, _, points, sigma_min = sample
        n = self._kinematics.n
        g_prev = state[:n]
        if self.phi_velocity == "measured":
            # phi depends on the sample only: computed once per sample too.
            if self._switch_key is not sample:
                self._switch = self._switching(sample, qdot[self._task])
                self._switch_key = sample
            phi, active, u, u_plus, G, F_static, eig_min = self._switch
        else:
            phi, active, u, u_plus, G, F_static, eig_min = self._switching(sample, state[n:])
        base = J_pinv @ p_dot_d
        bound = 0.0 if G is None else SlidingBound(F_static + G @ base, eig_min)  # (30)-(31)
        u, u_plus = FollowBound(u, u_plus, bound, self.amplitude_bound_factor)
        g = N @ (self._a * g_prev) + (1.0 - self._a) * u
        at = self._at
        qdot_d = s[at["qdot_d"]]
        qdot_d[:] = 0.0
        qdot_d[self._task] = base + g
        s[at["sigma"]] = sigma
        s[at["phi"]] = phi
        s[at["active"]] = active
        s[at["u_rr"]] = u
        s[at["f_rr"]] = g
        s[at["u_plus"]] = u_plus
        s[at["u_plus_bound"]] = bound
        s[at["points"]] = points
        s[at["sigma_min"]] = sigma_min
        ratio = 1.0 if self._qdot_max is None else float(np.max(np.abs(qdot_d) / self._qdot_max))
        s[at["qdot_d_sat"]] = qdot_d / ratio if ratio > 1.0 else qdot_d  # uniformly: direction kept

    def NextState(self, state, s) -> None:
        """Stores tick k's ``s`` in the state for tick k+1: g, and the command the robot was sent."""
        n = self._kinematics.n
        state[:n] = s[self._at["f_rr"]]
        state[n:] = s[self._at["qdot_d_sat"]][self._task]  # what the robot was sent (= qdot_d unsaturated)

    def _Update(self, context, discrete_state):
        self.NextState(discrete_state.get_mutable_value(self._state), self.signals(context))


def ConfigurationConstraints(
    config: RedundancyResolutionConfig,
    *,
    num_points: int | None = None,
    num_task_joints: int | None = None,
    where: str = "redundancy_resolution",
) -> list[ConfigurationConstraint]:
    """The constraint objects of the RRS's configuration, in its order; a bad value raises
    ScenarioError naming its field (``<where>.constraints[i].K``).

    ``num_points``: the robot's characteristic points (``robot.characteristic_frames``), which a
    scenario counts from 1; ``num_task_joints``: its task joints (``robot.task_joints``); None:
    not checked against a robot (the block does: :func:`AddRedundancyResolution`).
    """
    points, counted = (math.inf, "") if num_points is None else (num_points, f"{num_points} ")
    check = Checker()
    out = []
    for i, c in enumerate(config.constraints):
        at = f"{where}.constraints[{i}]"
        if isinstance(c, Walls | PointPlane):
            check.require(
                f"{at}.points",
                c.points,
                len(c.points) > 0 and all(isinstance(p, int) and 1 <= p <= points for p in c.points),
                f"1-based indices of the {counted}robot.characteristic_frames",
            )
        if isinstance(c, JointRange) and num_task_joints is not None:
            check.vector(f"{at}.q_mid", c.q_mid, num_task_joints, "rad, one per robot.task_joints")
        with FieldPaths(at):
            if isinstance(c, Walls):
                out.append(PointPlanes.Walls(c.y_e, c.y_f, [i - 1 for i in c.points], c.K))
            elif isinstance(c, PointPlane):
                out.append(PointPlanes.Plane(c.name, c.normal, c.offset, [i - 1 for i in c.points], c.K))
            elif isinstance(c, JointRange):
                out.append(JointLimits(c.q_mid, c.dq_max, c.K))
            elif isinstance(c, ToolOrientation):
                out.append(ToolCone(c.beta_max, c.K, canvas_normal=c.canvas_normal))
            else:  # pragma: no cover - the scenario's types are closed
                raise TypeError(f"unknown redundancy-resolution constraint {c!r}")
    return out


def AddRedundancyResolution(
    builder,
    config: RedundancyResolutionConfig,
    kinematics: RobotKinematics,
    *,
    qdot_max=None,
    period: float = ALGORITHM_PERIOD_S,
    constraints: Sequence[ConfigurationConstraint] = (),
    where: str = "redundancy_resolution",
    name: str = "redundancy_resolution",
) -> RedundancyResolution:
    """Adds the RRS of ``config`` on ``kinematics``, checked, named ``name``.

    Args:
        qdot_max: scale ``qdot_d_sat`` within these joint speeds (``limits.saturate_commands`` or
            ``saturate_qdot_d``), rad/s.
        constraints: more configuration constraints of your own, after the configuration's.

    Raises:
        ScenarioError: a field of ``config`` is wrong; the message names it.
    """
    scenario_constraints = ConfigurationConstraints(
        config, num_points=kinematics.k, num_task_joints=kinematics.n, where=where
    )
    with FieldPaths(where, qdot_max="limits.qdot_max"):
        block = RedundancyResolution(
            kinematics,
            [*scenario_constraints, *constraints],
            alpha=config.alpha,
            amplitude=config.amplitude,
            amplitude_bound_factor=config.amplitude_bound_factor,
            phi_velocity=config.phi_velocity,
            singular_threshold=config.singular_threshold,
            max_damping=config.max_damping,
            qdot_max=qdot_max,
            period=period,
        )
    return builder.AddNamedSystem(name, block)


def RrsSampleKernelParams(kinematics, constraints: Sequence, *, threshold: float, max_damping: float):
    """The constants of the RRS's new-sample kernel (J+, N and the constraints from the compiled
    kinematics), or None: the kinematics is Drake's, or a constraint is not PointPlanes, JointLimits
    or ToolCone."""

    if kinematics._kernel is None or sum(len(c.names) for c in constraints) > kernels.MAX_CONSTRAINTS:
        return None
    n = kinematics.n
    h = sum(len(c.names) for c in constraints)
    q_task = np.arange(kinematics.num_positions)[kinematics._position_columns]
    v_task = np.arange(kinematics.num_velocities)[kinematics._columns]
    params = [n, kinematics.k, h, len(constraints), threshold, max_damping, *q_task, *v_task]
    for c in constraints:
        if type(c) is PointPlanes:
            if np.any(c.points >= kinematics.k):
                return None
            params += [0, len(c.offsets), len(c.points), *c.normals.ravel(), *c.offsets, *c.points]
        elif type(c) is JointLimits and len(c.q_mid) == n:
            params += [1, *c.q_mid, *c.half_range]
        elif type(c) is ToolCone:
            params += [2, c.beta_max, *c.canvas_normal.n_W, *kinematics._tool_axis_T]
        else:
            return None
    return np.array(params, dtype=float)


def ConfigurationSigmaAlong(constraints: Sequence, kinematics, q_rows: np.ndarray) -> np.ndarray:
    """sigma of every configuration constraint at each row of q, (rows, h): in one compiled pass where
    the kinematics and every constraint have kernels (as the RRS computes a sample), else
    :func:`sm_drake.constraints.SigmaAlong`'s Python pass. What a run's metrics judge the true robot by."""
    params = RrsSampleKernelParams(kinematics, constraints, threshold=0.0, max_damping=1.0)
    if params is None:
        return SigmaAlong(constraints, kinematics, q_rows)
    q_rows = np.ascontiguousarray(q_rows, dtype=float).reshape(len(q_rows), kinematics.num_positions)
    h = sum(len(c.names) for c in constraints)
    velocity, sigma = np.empty((len(q_rows), 3)), np.empty((len(q_rows), h))
    v = np.zeros((len(q_rows), kinematics.num_velocities))  # sigma is a function of q alone
    kinematics._kernel.true_rows(kinematics._kernel_params, params, q_rows, v, velocity, sigma)
    return sigma
