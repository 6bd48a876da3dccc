"""``sm-drake bench``'s report: its measurements as the Markdown table BENCHMARKS.md shows
(:func:`Markdown`) and as ``bench.json`` and ``bench.md`` (:func:`WriteReport`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from sm_drake.files import WriteWhole


def _ms(x):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def Markdown(report: dict) -> str:
    a, r, c = report["algorithms"], report["run"], report["control_tick"]
    up = report["start_up"]
    lines = [
        f"Command: `{report['command']}`, {report['date']}; {report['machine']}; "
        f"sm-drake {report['sm_drake']}.",
        "Medians (p99) in microseconds, measured side by side in one process.",
        "",
        "**Per iteration, at t = 1.5 s of the paper's run (constraints acting)**",
        "",
        "| algorithm | the kernel | the tick's computation (its ports and state read alone) "
        "| LeafSystem update in the diagram | paper (compiled C-MEX) |",
        "|---|---|---|---|---|",
    ]
    for name, row in a.items():
        function = f"{row['function']['median_us']:.1f} ({row['function']['p99_us']:.1f})"
        if "reads" in row:
            function += f" ({row['reads']['median_us']:.1f})"
        if "new_sample" in row:
            function += f"; at a new 5 ms sample {row['new_sample']['median_us']:.1f}"
        kernel = row.get("kernels", "numpy")
        if "kernel" in row:
            kernel = f"{row['kernel']['median_us']:.2f} ({row['kernel']['p99_us']:.2f})"
            if "kernel_new_sample" in row:
                kernel += f"; at a new 5 ms sample {row['kernel_new_sample']['median_us']:.1f}"
        update = f"{row['update']['median_us']:.1f} ({row['update']['p99_us']:.1f})"
        lines.append(f"| {name} | {kernel} | {function} | {update} | {row['paper_us']} |")
    lines += [
        "",
        "**The whole run** (the default scenario, all blocks at 0.5 ms, the continuous plant)",
        "",
        "| | value |",
        "|---|---|",
        f"| simulated | {r['simulated_s']:.3f} s, {r['ticks']} ticks |",
        f"| wall time, no log / MCAP log | {r['wall_no_log_s']:.2f} s / {r['wall_mcap_log_s']:.2f} s |",
        f"| real-time factor, no log / MCAP log | {r['real_time_factor_no_log']:.2f} / "
        f"{r['real_time_factor_mcap_log']:.2f} (target: 5 with the log, 4 at the very least) |",
        f"| logging overhead | {100 * r['log_overhead']:.0f} % (target: under 30 %) |",
        f"| offline (integrator robot, no plant), no log / plan file | {r['wall_offline_s']:.3f} s / "
        f"{r['wall_offline_plan_s']:.2f} s: {r['offline_speedup_no_log']:.0f}x / "
        f"{r['offline_speedup_logged']:.1f}x faster than online; real-time factor "
        f"{r['real_time_factor_offline']:.0f} / {r['real_time_factor_plan']:.1f} (targets: 10; a plan 20) |",
        f"| offline, the compiled Main Loop against Drake's Simulator over the diagram | "
        f"{r['wall_offline_s']:.3f} s against {r['wall_offline_simulator_s']:.2f} s: "
        f"{r['main_loop_speedup']:.0f}x (real-time factor {r['real_time_factor_offline']:.0f} against "
        f"{r['real_time_factor_offline_simulator']:.2f}); the same ticks, bit for bit |",
        f"| one control tick (every block, no plant), SM / QP | {c['sm']['median_us']:.0f} µs / "
        f"{c['qp']['median_us']:.0f} µs, ratio {c['ratio']:.2f} (target: 1/3 or less) |",
        f"| log size | {r['log_mb_per_simulated_s']:.2f} MB per simulated second |",
        f"| peak resident memory | {r['peak_rss_mb']:.0f} MB |",
        f"| start-up to the first tick: import / model and diagram / first tick | "
        f"{up['import_s']:.2f} s / {up['build_s']:.2f} s / {up['first_tick_s']:.3f} s; "
        f"`sm-drake run` of one tick {up['command_s']:.2f} s |",
        "",
        "**Same task, same constraints** (after t = 1 s; violations are the largest sigma > 0)",
        "",
        "| controller | time per tick | task time | PCA planes [m] | RRS constraints | joint speed [rad/s] "
        "| tracking error max / RMS [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    names = {
        "sm": "sliding modes (this project)",
        "qp": "QP, OSQP, CBF-style constraints",
        "diffik": "Drake DoDifferentialInverseKinematics (no planes, no cone: it cannot express them)",
    }
    for kind, row in report["baselines"].items():
        per_tick = (
            f"{c['sm']['median_us']:.0f} µs (whole tick)"
            if kind == "sm"
            else f"{row['solve_median_us']:.0f} µs solve ({row['solve_p99_us']:.0f})"
        )
        lines.append(
            f"| {names[kind]} | {per_tick} | {_ms(row['task_time_s'])} s | {row['pca_violation_m']:.4f} | "
            f"{row['rrs_violation']:.4f} | {row['joint_speed_violation_rad_s']:.3f} | "
            f"{1e3 * row['tracking_error_max_m']:.1f} / {1e3 * row['tracking_error_rms_m']:.1f} |"
        )
    lines += _Peers(report.get("peers"))
    lines += _MonteCarlo(report.get("montecarlo"))
    ct = report["cycle_time"]
    if ct:
        lines += [
            "",
            "**Cycle time** along the executed path under the same velocity limits",
            "",
            f"Bound {ct['bound_s']:.3f} s; SAA task time {ct['saa_task_time_s']:.3f} s, "
            f"{ct['ratio']:.3f} of the bound ({ct['ratio_after_start']:.3f} counting from "
            f"t = {ct['saa_start_s']:.3f} s, when lambda starts to move; target: within 1.03).",
        ]
    lines += [
        "",
        "**Growth** with N plane constraints on the RRS (cost per tick, µs: 9 ticks in 10 with held sensors,"
        " 1 with a new sample)",
        "",
        "| constraints | SM held / new sample / mean | QP held / new sample / mean |",
        "|---|---|---|",
    ]
    for count, row in report["growth"].items():
        sm, qp = row["sm"], row["qp"]
        lines.append(
            f"| {count} | {sm['tick_us']:.1f} / {sm['sample_us']:.1f} / {sm['mean_us']:.1f} | "
            f"{qp['tick_us']:.1f} / {qp['sample_us']:.1f} / {qp['mean_us']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def _Peers(peers: dict | None) -> list[str]:
    """The tick against mink and the QP baseline, and what bounds the scheme's: the same tick with no
    arithmetic (Drake dispatching the Python blocks)."""
    if not peers:
        return []
    if "skipped" in peers:
        return ["", peers["skipped"]]
    lines = [
        "",
        f"**The whole tick against the peers** (µs, mean of 9 ticks with held sensors and 1 at a new sample "
        f"(held / new sample), at t = {peers['at_s']:g} s of each one's run; {peers['rounds']} alternating "
        f"rounds of {peers['repeat']} ticks; mink {peers.get('mink', '')} with the same planes, cone, joint "
        f"ranges and speeds as Limits, solver {peers['solver']})",
        "",
        "| robot | sliding modes (this project) | the same tick with no arithmetic | sliding modes, the "
        "compiled Main Loop | QP baseline (OSQP) | mink in the robot loop | mink alone (its kinematics and "
        "QP) | of which the QP solver | SM / mink alone | compiled SM / mink alone | SM / QP |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(row):
        return f"{row['mean_us']:.0f} ({row['held_us']:.0f} / {row['new_sample_us']:.0f})"

    def compiled(row):
        return f"{row['mean_us']:.1f} ({row['held_us']:.1f} / {row['new_sample_us']:.1f})"

    for robot, row in peers["robots"].items():
        lines.append(
            f"| {robot} | {cell(row['sm'])} | {cell(row['sm_floor'])} | {compiled(row['sm_compiled'])} | "
            f"{cell(row['qp'])} | {cell(row['mink'])} | {cell(row['mink_alone'])} | "
            f"{row['mink_qp_solve']['held_us']:.0f} | {row['ratio_to_mink_alone']:.2f} | "
            f"{row['compiled_ratio_to_mink_alone']:.3f} | {row['ratio_to_qp']:.2f} |"
        )
    lines.append("")
    bounds = "; ".join(
        f"{robot}: {row['sm_floor']['mean_us']:.0f} of its {row['sm']['mean_us']:.0f} µs "
        f"({100 * row['sm_floor']['mean_us'] / row['sm']['mean_us']:.0f} %), already "
        f"{row['sm_floor']['mean_us'] / row['mink_alone']['mean_us']:.2f} of mink's tick"
        for robot, row in peers["robots"].items()
    )
    lines.append(
        "Target: the scheme's tick at most 1/3 of mink's. What bounds the diagram's: Drake dispatching its "
        f"Python blocks, the tick with no arithmetic at all, {bounds}. The compiled Main Loop runs the same "
        "kernels without that dispatch (offline: Section 6's integrator robot; a plant needs the Simulator)."
    )
    return lines


def _MonteCarlo(mc: dict | None) -> list[str]:
    if not mc:
        return []
    return [
        "",
        f"**Monte Carlo** (`sm-drake montecarlo`'s study on a local Dask cluster: {mc['runs']} perturbed "
        f"online runs of at most {mc['simulated_s_per_run']:g} s on {mc['workers']} workers; "
        + ", ".join(f"{outcome} {count}" for outcome, count in mc["outcomes"].items())
        + f"): {mc['runs_per_minute']:.1f} runs per minute once the cluster is up "
        f"({mc['cluster_start_s']:.1f} s to start it). Each run is online: the plant's dynamics need "
        "Drake's Simulator, so the Main Loop does not apply.",
    ]


def ReportPaths(out_dir: str | Path) -> tuple[Path, Path]:
    """The report's two files in ``out_dir``: ``bench.json`` and ``bench.md``."""
    out = Path(out_dir)
    return out / "bench.json", out / "bench.md"


def WriteReport(report: dict, out_dir: str | Path) -> tuple[Path, Path]:
    """Writes the report's two files (:func:`ReportPaths`), each whole."""
    json_path, md_path = ReportPaths(out_dir)
    WriteWhole(json_path, json.dumps(report, indent=2, default=float) + "\n")
    WriteWhole(md_path, Markdown(report))
    return json_path, md_path
