"""One row of docs/choices.md's table of cycle-time variants, per scenario.

Run:  .venv/bin/python tools/cycle_time_variants.py [--scenario NAME ...] [--set KEY=VALUE ...]
                                                     [--optimal 30,10,6]

For each scenario (default: the paper's, arm4r_flower and panda_wall_painting) it runs the scenario
with the overrides and prints, after the scenario's transient (``simulation.transient``):

- the task time, ``sm-drake bench``'s cycle-time bound along the executed path (the least time any
  speed profile takes along it under the same velocity limits, ``CycleTimeBound``) and their ratio;
- the robot's joint speed nearest its limit (its excess over the limit, the joint, the time above
  the limit + 2 %), and the SAA's uncapped command qdot_d's;
- the ringing (``summary.Ringing``: RMS of qdot about its centred 100 ms average, worst joint);
- the largest PCA sigma (on p*_ref, the whole run) and RRS sigma (the true state), mm or 1e-3;
- the true tcp speed's peak against its limit, the tracking error, how often the cap on qdot_d acted.

``--optimal A1,A2,...`` adds, along the same executed path, the velocity-only time-optimal profile
(the bound) and time-optimal profiles with every joint's acceleration also within A rad/s^2, each with
its time and its ringing by the same measure: what the ringing of a near-optimal profile can be along
that path. Numbers are for the docs, not tests.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sm_drake.load import LoadScenario
from sm_drake.run.simulate import SimulationResult, simulate
from sm_drake.run.summary import Ringing, summarize
from sm_drake.scenario import DEFAULT_SCENARIO, JointSpeedLimits
from sm_drake.studies.bench import CycleTimeBound

SCENARIOS = [DEFAULT_SCENARIO, "arm4r_flower", "panda_wall_painting"]
TOLERANCE = 0.02  # the target: every joint within its limit + 2 % after the transient


def Row(result: SimulationResult) -> dict:
    scenario = result.scenario
    T = scenario.simulation.algorithm_period
    after = result.t > scenario.simulation.transient
    limits = JointSpeedLimits(scenario.limits, result.qdot.shape[1])
    robot = np.abs(result.qdot[after]) / limits
    rrs = result.signals["redundancy_resolution"]
    command = np.abs(rrs["qdot_d"][after]) / limits
    sent = np.abs(rrs["qdot_d_sat"][after]) / limits
    with np.errstate(invalid="ignore", divide="ignore"):  # the cap's factor: 1 where it did not act
        scale = np.where(command.max(axis=1) > 0, sent.max(axis=1) / command.max(axis=1), 1.0)
    ticks = round(scenario.joint_controller.period / T)
    sampling = (np.flatnonzero(after) % ticks) == 0
    summary = summarize(result)
    tcp_speed = np.linalg.norm(result.tcp_velocity(), axis=1)
    bound = CycleTimeBound(result) if result.completed else None
    return {
        "scenario": scenario.name,
        "task_s": result.task_time,
        "bound_s": bound["bound_s"] if bound else math.nan,
        "ratio": bound["ratio"] if bound else math.nan,
        "joint_excess": float(robot.max() - 1.0),
        "joint": int(robot.max(axis=0).argmax()) + 1,
        "time_above_s": float((robot > 1 + TOLERANCE).any(axis=1).sum() * T),
        "command_excess": float(command.max() - 1.0),
        "sent_excess": float(sent.max() - 1.0),
        "capped_samples": float((scale[sampling] < 1.0).mean()) if sampling.any() else 0.0,
        "least_scale": float(scale[sampling].min()) if sampling.any() else 1.0,
        "ringing": summary.ringing,
        "ringing_joint": summary.ringing_joint,
        "pca_sigma": float(result.signals["path_conditioning"]["sigma"].max()),
        "rrs_sigma": float(result.configuration_sigma()[after].max()),
        "tcp_excess": float(tcp_speed[after].max() / scenario.limits.p_dot_max) - 1.0,
        "error_max_m": summary.error_max,
        "error_rms_m": summary.error_rms,
    }


def Format(r: dict) -> str:
    return (
        f"{r['scenario']}: task {r['task_s']:.3f} s, bound {r['bound_s']:.3f} s, ratio {r['ratio']:.3f}; "
        f"joint {r['joint']} {100 * r['joint_excess']:+.1f} % of its limit "
        f"({r['time_above_s']:.3f} s above + {100 * TOLERANCE:g} %), "
        f"command {100 * r['command_excess']:+.1f} %, sent {100 * r['sent_excess']:+.1f} % "
        f"(capped at {100 * r['capped_samples']:.0f} % of the samples, down to {r['least_scale']:.3f}); "
        f"ringing {r['ringing']:.4f} rad/s (joint {r['ringing_joint']}); "
        f"PCA sigma {1e3 * r['pca_sigma']:.2f}, RRS sigma {1e3 * r['rrs_sigma']:.2f} (mm, 1e-3, mrad); "
        f"tcp {100 * r['tcp_excess']:+.1f} %; "
        f"error {1e3 * r['error_max_m']:.2f} / {1e3 * r['error_rms_m']:.2f} mm"
    )


def OptimalProfiles(result: SimulationResult, accelerations, samples: int = 8000, window: int = 31) -> list:
    """(limit, time s, ringing rad/s, joint) of time-optimal speed profiles along the executed path.

    The path is the run's q(lambda) (and the true tcp's), resampled at uniform lambda and smoothed
    by a cubic Savitzky-Golay filter of ``window`` samples for q' and q''. Each profile is the
    largest lambda_dot within lambda_dot_d, the tcp's and the joints' speed limits and, for a finite
    limit A, |q_i'' lambda_dot^2 + q_i' lambda_ddot| <= A for every joint (a backward then forward
    pass in lambda_dot^2), starting from rest where lambda starts to move.
    """
    from scipy.signal import savgol_filter

    scenario = result.scenario
    lam = result.signals["path_source"]["lambda"]
    lam_unique, first = np.unique(lam, return_index=True)
    grid = np.linspace(lam_unique[0], lam_unique[-1], samples)
    h = grid[1] - grid[0]
    q = np.column_stack([np.interp(grid, lam_unique, result.q[first, j]) for j in range(result.q.shape[1])])
    kinematics = result.handles.kinematics
    p = np.empty((samples, 3))
    for i, qi in enumerate(q):
        kinematics.set_positions(qi)
        p[i] = kinematics.tcp_position()
    q1 = savgol_filter(q, window, 3, deriv=1, delta=h, axis=0)
    q2 = savgol_filter(q, window, 3, deriv=2, delta=h, axis=0)
    p1 = np.linalg.norm(savgol_filter(p, window, 3, deriv=1, delta=h, axis=0), axis=1)
    qdot_max = JointSpeedLimits(scenario.limits, q.shape[1])
    with np.errstate(divide="ignore"):
        speed = np.minimum(
            scenario.speed_auto_regulation.lambda_dot_d,
            np.minimum(scenario.limits.p_dot_max / p1, (qdot_max / np.abs(q1)).min(axis=1)),
        )
    start = float(result.t[first[0]])
    out = []
    for a in accelerations:
        x = speed**2  # lambda_dot^2
        if math.isfinite(a):

            def bounds(k, xk, a=a):
                lo, hi = -math.inf, math.inf
                for c, b in zip(q1[k], q2[k] * xk, strict=True):
                    if abs(c) > 1e-9:
                        u1, u2 = (-a - b) / c, (a - b) / c
                        lo, hi = max(lo, min(u1, u2)), min(hi, max(u1, u2))
                return lo, hi

            for k in range(samples - 2, -1, -1):  # able to brake into every later point
                x[k] = min(x[k], max(0.0, x[k + 1] - 2 * h * bounds(k + 1, x[k + 1])[0]))
            x[0] = 0.0
            for k in range(samples - 1):  # and to accelerate from rest
                x[k + 1] = min(x[k + 1], x[k] + 2 * h * max(0.0, bounds(k, x[k])[1]))
        v = np.sqrt(np.maximum(x, 1e-12))
        t = np.concatenate([[0.0], np.cumsum(2 * h / (v[:-1] + v[1:]))])
        ticks = np.arange(0.0, t[-1], scenario.simulation.algorithm_period)
        qdot = np.column_stack([np.interp(ticks, t, q1[:, j] * v) for j in range(q.shape[1])])
        ringing = Ringing(ticks + start, qdot, scenario.simulation.transient)
        out.append((a, start + float(t[-1]), float(ringing.max()), int(ringing.argmax()) + 1))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", default=[], help="repeat for several (default: three)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--optimal", default="", metavar="A1,A2", help="joint acceleration limits, rad/s^2")
    args = parser.parse_args()
    for name in args.scenario or SCENARIOS:
        result = simulate(LoadScenario(name, args.overrides))
        print(Format(Row(result)), flush=True)
        if args.optimal:
            limits = [math.inf] + [float(a) for a in args.optimal.split(",")]
            for a, time, ringing, joint in OptimalProfiles(result, limits):
                what = "velocity limits only" if math.isinf(a) else f"joint accelerations <= {a:g} rad/s^2"
                print(
                    f"  time-optimal along this path, {what}: {time:.3f} s, ringing {ringing:.4f} (j{joint})"
                )


if __name__ == "__main__":
    main()
