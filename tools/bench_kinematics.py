"""Cost of each RobotKinematics call on the PUMA-560, in microseconds.

Run:  .venv/bin/python tools/bench_kinematics.py [--repeat 2000]

Each call is timed alone, many times in a row, at a fresh random configuration
set just before (so no result is reused); the table gives the median and the
99th percentile. For scale, the same quantities from roboticstoolbox-python
(its C-accelerated DH code) are timed beside them in the same run when it is
installed. Numbers are for planning, not tests: this machine is shared.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.robot.null_space import null_space_basis, null_space_projector, right_pseudo_inverse


def _time(call, setup, repeat: int) -> np.ndarray:
    samples = np.empty(repeat)
    for i in range(repeat):
        setup(i)
        start = time.perf_counter_ns()
        call()
        samples[i] = time.perf_counter_ns() - start
    return samples / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000, help="timed calls per row (default: %(default)s)")
    args = parser.parse_args()

    kinematics = RobotKinematics.Puma560()
    plant = kinematics.plant
    rng = np.random.default_rng(1)
    qs = rng.uniform(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits(), size=(args.repeat, 6))

    def at(i):
        kinematics.set_positions(qs[i])

    def nothing(i):
        pass

    kinematics.set_positions(qs[0])
    J = kinematics.tcp_jacobian()
    J_pinv = right_pseudo_inverse(J)
    B = null_space_basis(J)
    rows = [
        ("set_positions(q)", lambda: kinematics.set_positions(qs[1]), nothing),
        ("tcp_position()", kinematics.tcp_position, at),
        ("tcp_jacobian()  3x5", kinematics.tcp_jacobian, at),
        ("point_positions()  6x3", kinematics.point_positions, at),
        ("point_jacobians()  6x3x5", kinematics.point_jacobians, at),
        ("tool_axis()", kinematics.tool_axis, at),
        ("beta()", kinematics.beta, at),
        ("beta_gradient()", kinematics.beta_gradient, at),
        ("right_pseudo_inverse(J)", lambda: right_pseudo_inverse(J), nothing),
        ("null_space_projector(J, J_pinv)", lambda: null_space_projector(J, J_pinv), nothing),
        ("null_space_basis(J)", lambda: null_space_basis(J), nothing),
        ("null_space_basis(J, previous)", lambda: null_space_basis(J, previous=B), nothing),
    ]

    def one_tick():
        kinematics.set_positions(qs[2])
        kinematics.tcp_position()
        J = kinematics.tcp_jacobian()
        kinematics.point_positions()
        kinematics.point_jacobians()
        kinematics.beta()
        kinematics.beta_gradient()
        null_space_projector(J, right_pseudo_inverse(J))

    rows.append(("all of the above that a tick needs", one_tick, nothing))

    try:
        import roboticstoolbox as rtb
        from spatialmath import SE3

        corke = rtb.models.DH.Puma560()
        corke.links[0].d = 0.0
        corke.tool = SE3.Tz(0.45)
        rows += [
            ("[rtb] fkine(q)", lambda: corke.fkine(qs[3]), nothing),
            ("[rtb] jacob0(q)  6x6", lambda: corke.jacob0(qs[3]), nothing),
        ]
    except ImportError:
        pass

    print(f"{'call':<40} {'median us':>10} {'p99 us':>10}")
    for name, call, setup in rows:
        for i in range(50):  # warm-up
            setup(i % args.repeat)
            call()
        samples = _time(call, setup, args.repeat)
        print(f"{name:<40} {np.median(samples):10.2f} {np.percentile(samples, 99):10.2f}")


if __name__ == "__main__":
    main()
