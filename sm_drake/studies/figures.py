"""The paper's Figs. 5-12, drawn from an MCAP log alone.

``sm-drake figures LOG [--out DIR]`` reads the log's signal channels, its /tf
channel and its ``scenario`` metadata (for the limits to draw), and writes
one PNG per figure and an ``index.html`` that shows them with captions.
Nothing is recomputed from a model: what is drawn is what the run logged.
Each figure's caption states the result the paper's text claims for it and
whether this log shows it, within the tolerances of ``sm_drake.run.summary``
(:mod:`sm_drake.studies.figure_claims`); what a figure reads of the log is
:func:`sm_drake.studies.figure_log.ReadLog`'s.
"""

from __future__ import annotations

import functools
import html
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display

import matplotlib.pyplot as plt
import numpy as np

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.files import NewPartial, WriteWhole
from sm_drake.run.metrics import CONSTRAINT_TOLERANCE, SPEED_TOLERANCE
from sm_drake.scenario import JointRange, JointSpeedLimits, PointPlane, Walls
from sm_drake.studies.figure_claims import (
    EveryPcaConstraintActs,
    FourRrsConstraintsAct,
    LambdaWaitsThenRuns,
    PStarWithinThePlanes,
    RrsConstraintsHold,
    SpeedsWithinLimitsAfterTheStart,
)
from sm_drake.studies.figure_log import Log, ReadLog, TcpSpeed
from sm_drake.studies.two_processes import InTwoProcesses

DPI = 110


def _legend(ax, **options) -> None:
    """A legend, when the axes have labelled lines (a scenario may have no constraints to draw)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**options)


def _layout(fig) -> None:
    """``fig.tight_layout()``, set once: no layout engine is left on the figure (savefig would draw it
    a second time first, without rendering, to run the engine again).

    A legend that fits in its axes lies inside them wherever it goes, so it takes none of the
    layout's room: it is left out of the layout, and its "best" place (a search over every point of
    every line) is sought once, when the figure is drawn, not once more for the layout.
    """
    renderer = fig.canvas.get_renderer()
    inside = [
        legend
        for ax in fig.axes
        if (legend := ax.get_legend()) is not None and legend.get_in_layout() and _Fits(legend, renderer)
    ]
    for legend in inside:
        legend.set_in_layout(False)
    try:
        fig.tight_layout()
    finally:
        for legend in inside:
            legend.set_in_layout(True)
    fig.set_layout_engine(None)


def _Fits(legend, renderer) -> bool:
    """Whether the legend's box fits in what it is anchored to (its axes), less the pad it keeps."""
    box = legend.get_children()[0].get_bbox(renderer)  # the legend's box (its frame is drawn around it)
    anchor = legend.get_bbox_to_anchor()
    pad = 2 * legend.borderaxespad * renderer.points_to_pixels(legend.prop.get_size_in_points())
    return box.width <= anchor.width - pad and box.height <= anchor.height - pad


def _save(fig, out: Path, name: str) -> Path:
    """The figure as ``out/<name>.png``, written whole (into a helper file, then renamed: a link
    there is replaced, never written through). The PNG is compressed at zlib's fastest level: the
    same pixels, in files a tenth larger, written in a third of the time."""
    path = out / f"{name}.png"
    _layout(fig)
    partial = NewPartial(path)
    try:
        fig.savefig(partial, dpi=DPI, format="png", pil_kwargs={"compress_level": 1})
        partial.replace(path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


def _active_plot(ax, t, active, names, title):
    """Active constraints as stacked 0/1 traces, one row per constraint that ever acted."""
    rows = [i for i in range(active.shape[1]) if active[:, i].any()]
    for level, i in enumerate(rows):
        ax.fill_between(t, level, level + 0.8 * active[:, i], step="post", alpha=0.8, label=names[i])
    ax.set_yticks([level + 0.4 for level in range(len(rows))], [names[i] for i in rows])
    ax.set_ylim(-0.2, max(1, len(rows)))
    ax.set_title(title)


def Figure5(log: Log, out: Path) -> Path:
    """3D view of the original and modified paths and the robot at t = 0."""
    ps, pc, kc = (
        log.channels["/path_source"],
        log.channels["/path_conditioning"],
        log.channels["/kinematic_controller"],
    )
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*ps["p_ref"].T, color="0.6", lw=1, label="original path p_ref")
    ax.plot(*pc["p_ref_star"].T, color="tab:green", lw=1.2, label="modified path p*_ref")
    ax.plot(*kc["p"].T, color="tab:blue", lw=0.8, ls=":", label="tracked point p")
    frames = log.robot_points_t0
    # The robot's bodies in the model's order (the first is the base, fixed to the world), then the nozzle.
    chain = [*log.robot_bodies[1:], "nozzle"] if "nozzle" in frames else log.robot_bodies[1:]
    if chain:
        points = np.array([frames[f] for f in chain])
        ax.plot(*points.T, "-o", color="k", lw=2.5, ms=4, label="robot at t = 0")
    if "nozzle" in frames and "tcp" in frames:
        segment = np.array([frames["nozzle"], frames["tcp"]])
        ax.plot(*segment.T, "--", color="tab:orange", lw=1.5, label="stand-off (nozzle to target)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_box_aspect((1, 1, 1))
    _legend(ax, loc="upper left", fontsize=8)
    ax.set_title("Fig. 5: paths and the robot at t = 0")
    return _save(fig, out, "fig05_paths_3d")


def Figure6(log: Log, out: Path) -> Path | None:
    """Joint torques (None for an offline plan's log: its integrator robot has none)."""
    if "/joint_controller" not in log.channels:
        return None
    t, tau = log.t["/joint_controller"], log.channels["/joint_controller"]["tau"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, joints in zip(axes, ((0, 1, 2), (3, 4, 5)), strict=True):
        for j, style in zip(joints, ("-", "--", "-."), strict=False):
            if j < tau.shape[1]:
                ax.plot(t, tau[:, j], style, lw=1, label=f"tau{j + 1}")
        ax.set_ylabel("torque [N m]")
        _legend(ax, fontsize=8, ncol=3)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("Fig. 6: joint torques")
    return _save(fig, out, "fig06_torques")


def Figure7(log: Log, out: Path) -> Path:
    """PCA behaviour: active constraints, min phi_PC, f_PC."""
    t, pc = log.t["/path_conditioning"], log.channels["/path_conditioning"]
    names = log.constraints["path_conditioning"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    _active_plot(axes[0], t, pc["active"], names, "(a) active workspace constraints")
    axes[1].plot(t, pc["phi"].max(axis=1, initial=-np.inf), lw=0.8)  # no line with no constraints
    axes[1].axhline(0, color="k", lw=0.5)
    axes[1].set_ylabel("max phi_PC [m]")
    axes[1].set_title("(b) largest PCA constraint function: the switch's argument, eq. (20)")
    for i, axis in enumerate("xyz"):
        axes[2].plot(t, pc["f_pc"][:, i], lw=1, label=f"f_PC,{axis}")
    axes[2].set_ylabel("f_PC [m]")
    _legend(axes[2], fontsize=8, ncol=3)
    axes[2].set_title("(c) correction of the reference")
    axes[2].set_xlabel("time [s]")
    fig.suptitle("Fig. 7: path conditioning")
    return _save(fig, out, "fig07_path_conditioning")


def _view_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, str]]:
    """(origin, e1, e2, axis names) of a view square to the plane that fits ``points`` best, seen from
    the side away from the world's origin: e2 is the world's z (else y) as it appears in the plane, up.
    For a path in a plane normal to a world axis, the other two axes, from the world's origin."""
    centre = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - centre, full_matrices=False)
    normal = Vt[2] if Vt[2] @ centre >= 0 else -Vt[2]
    axis = int(np.argmax(np.abs(normal)))
    if abs(normal[axis]) > 1 - 1e-9:
        e1, e2 = np.delete(np.eye(3), axis, axis=0)
        return np.zeros(3), e1, e2, tuple(np.delete(np.array(["x", "y", "z"]), axis))
    for up in np.eye(3)[[2, 1]]:
        e2 = up - (up @ normal) * normal
        if np.linalg.norm(e2) > 0.1:
            break
    e2 = e2 / np.linalg.norm(e2)
    return centre, np.cross(e2, normal), e2, ("u", "v")


def Figure8(log: Log, out: Path) -> Path:
    """p_ref, p*_ref and p seen square to the path's plane (a front view for the paper's canvas), with
    the workspace planes' traces dashed."""
    ps, pc, kc = (
        log.channels["/path_source"],
        log.channels["/path_conditioning"],
        log.channels["/kinematic_controller"],
    )
    origin, e1, e2, names = _view_axes(ps["p_ref"])

    def view(p):
        return (p - origin) @ e1, (p - origin) @ e2

    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.plot(*view(ps["p_ref"]), color="0.6", lw=1, label="original p_ref")
    ax.plot(*view(pc["p_ref_star"]), color="tab:green", lw=1.2, label="modified p*_ref")
    ax.plot(*view(kc["p"]), color="tab:blue", lw=0.8, ls=":", label="tracked point p")
    ax.set_aspect("equal")
    ax.margins(0.15)
    limits = ax.get_xlim(), ax.get_ylim()
    for constraint in WorkspaceConstraints(log.scenario.path_conditioning):
        for n, d in zip(constraint.normals, constraint.offsets, strict=True):
            g = np.array(
                [n @ e1, n @ e2]
            )  # the plane n . p = d meets the view on g . (a, b) = d - n . origin
            if np.linalg.norm(g) < 1e-6 * np.linalg.norm(n):
                continue  # parallel to the view
            point = (d - n @ origin) * g / (g @ g)
            ax.axline(point, point + np.array([-g[1], g[0]]), color="k", ls="--", lw=0.8)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    _legend(ax, fontsize=8, loc="upper right")
    view_name = (
        "front view" if names == ("y", "z") else f"view square to the path's plane ({names[0]}, {names[1]})"
    )
    ax.set_title(f"Fig. 8: {view_name}, workspace limits dashed")
    return _save(fig, out, "fig08_front_view")


def Figure9(log: Log, out: Path) -> Path:
    """RRS behaviour: active constraints, min phi_RR, f_RR."""
    t, rr = log.t["/redundancy_resolution"], log.channels["/redundancy_resolution"]
    names = log.constraints["redundancy_resolution"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    _active_plot(axes[0], t, rr["active"], names, "(a) active C-space constraints")
    axes[1].plot(t, rr["phi"].max(axis=1, initial=-np.inf), lw=0.8)
    axes[1].axhline(0, color="k", lw=0.5)
    axes[1].set_ylabel("max phi_RR [m, 1, rad]")
    axes[1].set_title("(b) largest RRS constraint function: the switch's argument, eq. (28)")
    for i in range(rr["f_rr"].shape[1]):
        axes[2].plot(t, rr["f_rr"][:, i], lw=0.8, label=f"joint {i + 1}")
    axes[2].set_ylabel("B f_RR [rad/s]")
    _legend(axes[2], fontsize=8, ncol=5)
    axes[2].set_title("(c) correction in the null space")
    axes[2].set_xlabel("time [s]")
    fig.suptitle("Fig. 9: redundancy resolution")
    return _save(fig, out, "fig09_redundancy_resolution")


def Figure10(log: Log, out: Path) -> Path:
    """RRS constraints fulfilled: top view of the link points, normalized joints, tool angle."""
    t = log.t["/redundancy_resolution"]
    rr = log.channels["/redundancy_resolution"]
    names = log.constraints["redundancy_resolution"]
    points = rr["points"].reshape(len(t), -1, 3)
    fig = plt.figure(figsize=(11, 7))
    ax = fig.add_subplot(1, 2, 1)
    for i in range(points.shape[1]):
        if np.ptp(points[:, i, :2], axis=0).max() > 1e-9:  # p1 is static: not drawn (footnote 7)
            ax.plot(points[:, i, 0], points[:, i, 1], lw=1, label=f"p{i + 1}")
    kc = log.channels["/kinematic_controller"]
    ax.plot(kc["p"][:, 0], kc["p"][:, 1], lw=1, color="k", label="tracked point p")
    for c in log.scenario.redundancy_resolution.constraints:
        if isinstance(c, Walls):
            for y in (c.y_e, c.y_f):
                ax.axhline(y, color="k", ls="--", lw=0.7)
        elif isinstance(c, PointPlane) and abs(abs(c.normal[1]) - np.linalg.norm(c.normal)) < 1e-9:
            ax.axhline(c.offset / c.normal[1], color="k", ls="--", lw=0.7)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="box")
    _legend(ax, fontsize=8)
    ax.set_title("(a) top view; wall planes dashed")
    ax = fig.add_subplot(2, 2, 2)
    q = log.channels["/robot"]["q"]
    t_robot = log.t["/robot"]
    for c in log.scenario.redundancy_resolution.constraints:
        if isinstance(c, JointRange):
            q_norm = (q[:, : len(c.q_mid)] - np.array(c.q_mid)) / (np.array(c.dq_max) / 2)
            for i in range(q_norm.shape[1]):
                ax.plot(t_robot, q_norm[:, i], lw=1, label=f"q{i + 1}")
            ax.axhline(1, color="k", ls="--", lw=0.7)
            ax.axhline(-1, color="k", ls="--", lw=0.7)
    ax.set_ylabel("q_norm [1]")
    _legend(ax, fontsize=7, ncol=5)
    ax.set_title("(b) normalized joint positions")
    ax = fig.add_subplot(2, 2, 4)
    if "or" in names:
        ax.plot(t, rr["sigma"][:, names.index("or")], lw=1)
        ax.axhline(0, color="k", ls="--", lw=0.7)
    ax.set_ylabel("sigma_RR,or [rad]")
    ax.set_xlabel("time [s]")
    ax.set_title("(c) tool orientation constraint function")
    fig.suptitle("Fig. 10: fulfilment of the RRS constraints")
    return _save(fig, out, "fig10_rrs_constraints")


def Figure11(log: Log, out: Path) -> Path:
    """SAA: lambda_dot and the two scale factors."""
    t, saa = log.t["/speed_auto_regulation"], log.channels["/speed_auto_regulation"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    lambda_dot_d = log.scenario.speed_auto_regulation.lambda_dot_d
    axes[0].plot(t, saa["lambda_dot"] / lambda_dot_d, lw=1)
    axes[0].set_ylabel("f_SA = lambda_dot / lambda_dot_d")
    axes[0].set_title("(a) scale factor f_SA,W f_SA,J")
    axes[1].plot(t, saa["f_w"], lw=1, color="tab:orange")
    axes[1].set_ylabel("f_SA,W")
    axes[1].set_title("(b) workspace speed")
    axes[2].plot(t, saa["f_j"], lw=1, color="tab:green")
    axes[2].set_ylabel("f_SA,J")
    axes[2].set_title("(c) joint speeds")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    fig.suptitle("Fig. 11: speed auto-regulation")
    return _save(fig, out, "fig11_speed_auto_regulation")


def Figure12(log: Log, out: Path) -> Path:
    """Errors, normalized workspace speed, joint velocities."""
    kc, robot = log.channels["/kinematic_controller"], log.channels["/robot"]
    t = log.t["/kinematic_controller"]
    p_dot_max = log.scenario.limits.p_dot_max
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, axis in enumerate("xyz"):
        axes[0].plot(t, kc["e_p"][:, i] * 1e3, lw=1, label=f"e_{axis}")
    axes[0].set_ylabel("e_p [mm]")
    _legend(axes[0], fontsize=8, ncol=3)
    axes[0].set_title("(a) workspace position errors")
    t_speed, speed = TcpSpeed(log)
    axes[1].plot(t_speed, speed / p_dot_max, lw=1)
    axes[1].axhline(1, color="k", ls="--", lw=0.7)
    axes[1].set_ylabel("|p_dot| / p_dot_max")
    axes[1].set_title("(b) normalized workspace speed")
    qdot = robot["qdot"]
    limits = JointSpeedLimits(log.scenario.limits, qdot.shape[1])
    one_limit = bool(np.all(limits == limits[0]))
    for i in range(qdot.shape[1]):
        (line,) = axes[2].plot(log.t["/robot"], qdot[:, i], lw=0.8, label=f"qdot{i + 1}")
        if not one_limit or i == 0:  # each joint's own limit, dashed in its colour (black if all share one)
            color = "k" if one_limit else line.get_color()
            for sign in (1, -1):
                axes[2].axhline(sign * limits[i], color=color, ls="--", lw=0.7)
    axes[2].set_ylabel("qdot [rad/s]")
    _legend(axes[2], fontsize=7, ncol=6)
    axes[2].set_title("(c) joint velocities")
    axes[2].set_xlabel("time [s]")
    fig.suptitle("Fig. 12: SAA constraints after the initial error correction")
    return _save(fig, out, "fig12_errors_speeds")


# (draw, label, what it shows, the paper's claim or None, its check)
FIGURES = (
    (
        Figure5,
        "Fig. 5",
        "3D view of the original and modified paths, the tracked point and the robot at t = 0.",
        None,
        None,
    ),
    (Figure6, "Fig. 6", "Joint torques from the joint controller.", None, None),
    (
        Figure7,
        "Fig. 7",
        "Path conditioning: active constraints, largest phi_PC, correction f_PC.",
        "every workspace constraint becomes active at some point",
        EveryPcaConstraintActs,
    ),
    (
        Figure8,
        "Fig. 8",
        "Front view (square to the path's plane) of p_ref, p*_ref and p, with the workspace planes dashed.",
        "the modified path p*_ref stays within the workspace planes",
        PStarWithinThePlanes,
    ),
    (
        Figure9,
        "Fig. 9",
        "Redundancy resolution: active constraints, largest phi_RR, null-space correction.",
        "four different C-space constraints become active at least once",
        FourRrsConstraintsAct,
    ),
    (
        Figure10,
        "Fig. 10",
        "Top view of the link points with the walls; normalized joints; tool angle.",
        "the C-space constraints of all three kinds are fulfilled",
        RrsConstraintsHold,
    ),
    (
        Figure11,
        "Fig. 11",
        "Speed auto-regulation: lambda_dot / lambda_dot_d, f_SA,W and f_SA,J.",
        "lambda_dot is 0 while the initial error is corrected and lambda_dot_d when no velocity "
        "constraint is active",
        LambdaWaitsThenRuns,
    ),
    (
        Figure12,
        "Fig. 12",
        "Position errors, normalized workspace speed and joint velocities, each joint's limit dashed.",
        "the workspace speed and the joint velocities are within their limits except at the beginning",
        SpeedsWithinLimitsAfterTheStart,
    ),
)


def Claims(log: Log) -> list[tuple[str, str, str | None]]:
    """(figure label, the paper's claim, what departs from it here or None) for each figure with a claim."""
    return [(label, claim, check(log)) for _, label, _, claim, check in FIGURES if claim is not None]


def _caption(log: Log, label: str, shows: str, claim: str | None, check) -> str:
    text = f"<b>{html.escape(label)}.</b> {html.escape(shows)}"
    if claim is None:
        return text
    departure = check(log)
    if departure is None:
        return f"{text} The paper: {html.escape(claim)}. This run shows it."
    return (
        f"{text} <b>Departs from the paper</b>, which states that {html.escape(claim)}: "
        f"{html.escape(departure)}."
    )


def DrawFigures(log_path: str | Path, out_dir: str | Path, *, fork: bool | None = None) -> list[Path]:
    """Draws Figs. 5-12 of the log into ``out_dir`` (created) and writes ``index.html``.

    The figures are drawn by this process and a fork of it
    (:func:`~sm_drake.studies.two_processes.InTwoProcesses`; ``fork``: whether,
    default where two cores are), the same files either way.

    Each file is written whole (:func:`~sm_drake.files.WriteWhole`): a stop
    leaves each figure as it was or as it is drawn, never torn.

    An offline plan's log has no torques: Fig. 6 is left out, and the page says so.
    Returns the figures' paths, then the page's.
    """
    log = ReadLog(log_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # Drawn on two cores; meanwhile this process judges the claims (the captions), which draw nothing.
    # Figs. 12 to 5, the last first: they have the most panels (Figs. 9, 10, 12 cost the most), so the
    # two processes end on small ones, about together.
    last_first, captions = InTwoProcesses(
        [functools.partial(draw, log, out) for draw, *_ in reversed(FIGURES)],
        lambda: [_caption(log, label, shows, claim, check) for _, label, shows, claim, check in FIGURES],
        fork=fork,
    )
    figures = last_first[::-1]
    drawn = [
        (path, label, caption)
        for path, (_, label, *_), caption in zip(figures, FIGURES, captions, strict=True)
    ]
    paths = [path for path, _, _ in drawn if path is not None]
    items = "\n".join(
        f'<figure><img src="{html.escape(p.name)}" alt="{html.escape(label)}">'
        f"<figcaption>{caption}</figcaption></figure>"
        if p is not None
        else f"<p><b>{html.escape(label)}.</b> Not in this log: an offline plan's robot is an "
        "integrator, with no joint controller and no torques.</p>"
        for p, label, caption in drawn
    )
    duration = log.t["/path_source"][-1]
    title = f"sm-drake: {log.scenario.name}"
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        "<style>body{font-family:sans-serif;max-width:960px;margin:auto}img{max-width:100%}"
        "figure{margin:2em 0}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>Figures 5-12 of Gracia, Garelli &amp; Sala (2013), drawn from "
        f"<code>{html.escape(Path(log_path).name)}</code> ({duration:.3f} s simulated, "
        f"{len(log.t['/path_source'])} ticks). Each caption says what the paper's text states for the "
        f"figure and whether this run shows it: constraints within sigma &le; {CONSTRAINT_TOLERANCE:g} "
        f"(m, 1 or rad), speeds within their limits + {SPEED_TOLERANCE:.0%}, after the initial "
        f"{log.scenario.simulation.transient:g} s for the C-space constraints and the speeds.</p>"
        f"{items}</body></html>"
    )
    WriteWhole(out / "index.html", page)
    return [*paths, out / "index.html"]
