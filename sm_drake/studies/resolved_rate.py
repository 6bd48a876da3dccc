"""What the baselines share: a resolved-rate controller with the sliding-mode chain's inputs.

:class:`ResolvedRate` takes p_ref, p_ref_dot from the path source and the
sampled q, qdot, and gives qdot_d to the same joint controller; the QP
baselines (:mod:`sm_drake.studies.baselines`) and the mink peer
(:mod:`sm_drake.studies.mink_peer`) derive from it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from sm_drake.blocks.signals import SignalLayout, TickSystem
from sm_drake.robot.kinematics import RobotKinematics

DAMPING = 1e-4  # eps of the cost: keeps the QP strictly convex near singularities


class ResolvedRate(TickSystem):
    """Common ports and bookkeeping of the baselines: the inputs of the sliding-mode chain, qdot_d out.

    A subclass gives ``_solve(kinematics, q, qdot, p_dot_d, s)``, the task joints' qdot, and may
    give ``_on_new_sample()``, called once per new sensor sample.
    """

    def __init__(
        self, kinematics: RobotKinematics, K_p: float, extra_fields: Sequence[tuple[str, int | None, str]]
    ):
        super().__init__()
        self._kinematics = kinematics
        self.K_p = float(K_p)
        nq, nv = kinematics.num_positions, kinematics.num_velocities
        self._task = kinematics.task_velocity_indices
        self._p_ref = self.DeclareVectorInputPort("p_ref", 3)
        self._p_ref_dot = self.DeclareVectorInputPort("p_ref_dot", 3)
        self._q = self.DeclareVectorInputPort("q", nq)
        self._qdot = self.DeclareVectorInputPort("qdot", nv)
        layout = SignalLayout(
            [
                ("qdot_d", nv, "rad/s"),
                ("p", 3, "m"),
                ("e_p", 3, "m"),
                ("p_dot_d", 3, "m/s"),
                ("solve_time", None, "s"),
                *extra_fields,
            ]
        )
        self._DeclareSignals(layout, self._CalcSignals)
        self._at = layout.slices
        self._version = None

    def _sample(self, q, qdot):
        kinematics = self._kinematics
        kinematics.set_state(q, qdot)  # memoed by RobotKinematics, as for the SM blocks
        if kinematics.version != self._version:
            self._version = kinematics.version
            self._on_new_sample()
        return kinematics

    def _on_new_sample(self):
        pass

    def _CalcSignals(self, context, s):
        q, qdot = self._q.Eval(context), self._qdot.Eval(context)
        kinematics = self._sample(q, qdot)
        p = kinematics.tcp_position()
        e_p = self._p_ref.Eval(context) - p
        p_dot_d = self._p_ref_dot.Eval(context) + self.K_p * e_p
        start = time.perf_counter()
        qdot_task = self._solve(kinematics, q, qdot, p_dot_d, s)
        at = self._at
        s[at["solve_time"]] = time.perf_counter() - start
        qdot_d = s[at["qdot_d"]]
        qdot_d[:] = 0.0
        qdot_d[self._task] = qdot_task
        s[at["p"]] = p
        s[at["e_p"]] = e_p
        s[at["p_dot_d"]] = p_dot_d
