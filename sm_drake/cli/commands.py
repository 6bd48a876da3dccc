"""The ``sm-drake`` command line (its entry point is the light ``sm_drake.cli``).

``main()`` only parses arguments and reports; each subcommand is one short
function here, and the work is done by library functions that tests and
tools call directly.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import re
import signal
import socket
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sm_drake import __version__
from sm_drake.files import CheckOutputs, LockOutputs, LogExistsError, OutputError, PartialPath, WriteWhole
from sm_drake.load import LoadScenario, available_scenarios, scenario_path
from sm_drake.log.live import LiveView, LiveViewError
from sm_drake.log.mcap_log import LogWriteError
from sm_drake.log.mcap_reader import LogReadError, ReadSignalLog
from sm_drake.log.mcap_repair import RepairError, RepairMcapLog
from sm_drake.plan.plan import PlanError
from sm_drake.robot.models import (
    PUMA560_POSES_URL,
    PUMA560_TCP_FRAME,
    PUMA560_URL,
    LoadNamedPoses,
    MakePlant,
    ModelError,
)
from sm_drake.run.simulate import IntegrationError, NonFiniteError, TrappedError
from sm_drake.scenario import DEFAULT_SCENARIO, DumpScenario, ScenarioError, ScenarioNote, apply_override
from sm_drake.studies.montecarlo import ClusterError

EXIT_USAGE = 2  # bad input: nothing was run
EXIT_INCOMPLETE = 1  # the run ended before lambda reached its end
EXIT_FAULT = 3  # a fault stopped the run (a non-finite value, the integrator giving up); its log is valid
EXIT_TRAPPED = 4  # lambda stood still with constraints active (Section 6's trap); its log is valid
EXIT_PLAN_FAILED = 5  # sm-drake plan: the plan was written but failed its check
EXIT_OUTSIDE_LIMITS = 6  # the task completed with a constraint or speed limit outside its band; log valid
EXIT_IO = 74  # stdout or the log could not be written (a closed pipe, a full disk): sysexits' EX_IOERR


class _StdoutError(OSError):
    """Writing the standard output failed: not bad input, and nothing the command wrote is lost."""


class _GuardedStdout:
    """sys.stdout, with its write errors told apart from those of the command's own files."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except OSError as error:
            raise _StdoutError(error.errno, error.strerror) from None

    def flush(self):
        try:
            self._stream.flush()
        except OSError as error:
            raise _StdoutError(error.errno, error.strerror) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error in one line like every other refusal (exit 2)."""

    def error(self, message):
        self.exit(2, f"sm-drake: error: {message} (see {self.prog} --help)\n")


def _FileName(text: str) -> str:
    """An output file's name: not one that names a folder (``logs/``)."""
    if text.endswith(("/", os.sep)) or text in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"{text!r} names a folder; expected a file name")
    return text


def _ScenarioFile(args) -> list[str]:
    """The scenario file a command reads, as an input no output may replace (a packaged name: none)."""
    name = getattr(args, "scenario", None)
    path = scenario_path(name) if name else None
    return [str(path)] if path is not None and path.is_file() else []


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sm-drake",
        description=(
            "Integrated sliding-mode robot tracking (Gracia, Garelli & Sala, 2013) in Drake: "
            "speed auto-regulation, path conditioning and redundancy resolution."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sm-drake {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    model = commands.add_parser(
        "model",
        help="load a robot model and print its summary",
        description=(
            "Loads a robot model into a Drake MultibodyPlant and prints its joints, actuators, "
            "frames and named poses. Without arguments: the paper's PUMA-560 with spray gun."
        ),
    )
    model.add_argument(
        "--model",
        default=PUMA560_URL,
        metavar="URL|PATH",
        help="URDF/SDFormat file or package://sm_drake/... URL (default: %(default)s)",
    )
    model.add_argument(
        "--poses",
        metavar="URL|PATH",
        help="YAML file of named poses (default: the PUMA-560's, with the default model)",
    )
    run = commands.add_parser(
        "run",
        help="run a scenario (default: the paper's Section 7 case study) and print its summary",
        description=(
            "Simulates a scenario: the PUMA-560 (or your robot) tracking its path under the three "
            "sliding-mode algorithms of Fig. 1. Prints progress on simulated time and an end-of-run "
            "summary. Exits 0 only when the task completed (lambda reached its end) within its limits, "
            "1 when it did not complete, 2 on bad input, 3 when a fault (a non-finite value, the "
            "integrator giving up) stopped it, 4 when it was trapped (lambda still with constraints "
            "active), 6 when it completed "
            "with a constraint or a speed outside its band (sigma > 0.001, a speed over its limit "
            "+ 5 % after the transient; the line on stderr says which), 130/143 on Ctrl-C/SIGTERM."
        ),
        epilog=f"packaged scenarios: {', '.join(available_scenarios())}",
    )
    run.add_argument(
        "--scenario",
        metavar="NAME|PATH",
        help=f"packaged scenario name or YAML file (default: {DEFAULT_SCENARIO}; with --plan: the plan's)",
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. --set path_conditioning.amplitude=0.2 (repeatable)",
    )
    log = run.add_mutually_exclusive_group()
    log.add_argument(
        "--out",
        metavar="FILE",
        type=_FileName,
        help="the MCAP log of every signal (default: logs/<scenario name>.mcap, with --plan "
        "logs/<scenario name>.hybrid.mcap or .open_loop.mcap); see docs/log.md",
    )
    log.add_argument("--no-log", action="store_true", help="write no log")
    run.add_argument(
        "--overwrite", action="store_true", help="replace the log (and --html page) if it exists"
    )
    run.add_argument(
        "--meshcat", action="store_true", help="show the run live in Drake's Meshcat (prints its URL)"
    )
    run.add_argument(
        "--html", metavar="FILE", type=_FileName, help="save a self-contained Meshcat replay page of the run"
    )
    _AddLiveOptions(run)
    _AddLayoutOption(run)
    run.add_argument(
        "--print-scenario",
        action="store_true",
        help="print the scenario as resolved (file and overrides) and exit",
    )
    run.add_argument(
        "--plan",
        metavar="FILE",
        help="hybrid execution (Section 6): run online with this plan of sm-drake plan (.mcap or .csv) "
        "as reference, and compare them; the scenario is the plan's own (--set applies on top), "
        "and a plan for another scenario or robot, or one that failed its check, is refused",
    )
    run.add_argument(
        "--open-loop",
        action="store_true",
        help="with --plan: send the plan's joint velocities to the joint controller with no scheme "
        "in the loop (as a robot controller replaying it), and compare",
    )
    plan = commands.add_parser(
        "plan",
        help="offline execution (Section 6): make a joint-velocity plan against an integrator robot",
        description=(
            "Runs the scheme against a kinematic model of the robot (an integrator, q_dot = qdot_d; "
            "no dynamics) and writes the joint-velocity plan {qdot_d0, qdot_d1, ...} at the 5 ms "
            "command period with the positions it implies: an MCAP file (the offline run's log plus "
            "a /plan channel) and optionally a CSV. Checks it: task completed, no constraint "
            "violated, no trap. Exits 0 when the plan passed its check, 5 when it was written but "
            "failed it, 2 on bad input, 3 on a fault, 4 when trapped. Execute it with "
            "sm-drake run --plan FILE."
        ),
        epilog=f"packaged scenarios: {', '.join(available_scenarios())}",
    )
    plan.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        metavar="NAME|PATH",
        help="packaged scenario name or YAML file (default: %(default)s)",
    )
    plan.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field (repeatable), as for run",
    )
    plan.add_argument(
        "--out",
        metavar="FILE",
        type=_FileName,
        help="the plan (default: logs/<scenario name>.plan.mcap); see docs/log.md",
    )
    plan.add_argument(
        "--csv", metavar="FILE", type=_FileName, help="also write the plan as CSV (t, lambda, q_i, qdot_d_i)"
    )
    plan.add_argument("--overwrite", action="store_true", help="replace the plan files if they exist")
    _AddLiveOptions(plan)
    _AddLayoutOption(plan)
    figures = commands.add_parser(
        "figures",
        help="draw the paper's Figs. 5-12 from a run's MCAP log",
        description="Reads only the MCAP log and writes Figs. 5-12 as PNGs and an index.html.",
    )
    figures.add_argument("log", metavar="LOG", help="an MCAP log of sm-drake run")
    figures.add_argument(
        "--out", metavar="DIR", help="where to write them (default: LOG without .mcap, + _figures)"
    )
    figures.add_argument("--overwrite", action="store_true", help="replace figures already in DIR")
    bench = commands.add_parser(
        "bench",
        help="measure the algorithms, the run and the QP baselines side by side",
        description=(
            "Measures each algorithm's cost per iteration, the whole run with and without the log, "
            "a control tick against a QP baseline's, the baselines' results on the same task, the "
            "cycle-time bound and the growth with the number of constraints. Writes bench.json and "
            "bench.md."
        ),
    )
    bench.add_argument("--quick", action="store_true", help="shorter runs and fewer repeats (under a minute)")
    bench.add_argument("--out", metavar="DIR", default="logs", help="where to write (default: %(default)s)")
    montecarlo = commands.add_parser(
        "montecarlo",
        help="run the scenario many times with seeded perturbations, on a Dask cluster",
        description=(
            "Runs the scenario with seeded perturbations a real cell has (controller model +/-20 %, "
            "sensor noise, joint-controller gain error, one tick of extra latency) on a Dask "
            "distributed cluster, and reports the distributions of task time, violations and "
            "tracking error, and how many runs completed."
        ),
    )
    montecarlo.add_argument("--runs", type=int, default=8, help="number of runs (default: %(default)s)")
    montecarlo.add_argument("--seed", type=int, default=0, help="the study's seed (default: %(default)s)")
    montecarlo.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="NAME|PATH")
    montecarlo.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    montecarlo.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local cluster)",
    )
    montecarlo.add_argument("--workers", type=int, help="local workers (default: one per core)")
    layout = commands.add_parser(
        "layout",
        help="write a Foxglove layout made from a log's own channels (Layouts, Import from file)",
        description=(
            "Reads an MCAP log of sm-drake (a run, a plan, a hybrid or open-loop execution, a diagram "
            "of yours) and writes a Foxglove layout for it: the 3D robot, paths and planes (if the log "
            "has /tf and /scene) beside plots like the paper's figures, titled with their units and "
            "labelled by constraint, axis and joint, every series a path of that log."
        ),
    )
    layout.add_argument("log", metavar="LOG", help="an MCAP log of sm-drake")
    layout.add_argument(
        "--out", metavar="FILE", type=_FileName, help="the layout (default: LOG with .layout.json)"
    )
    layout.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    repair = commands.add_parser(
        "repair",
        help="recover a damaged MCAP log (a killed run) into a valid file",
        description=(
            "Reads a damaged MCAP log as far as it is whole (a run killed with SIGKILL leaves no "
            "footer) and writes every whole record to a new, valid file. Never overwrites."
        ),
    )
    repair.add_argument("log", metavar="LOG", help="the damaged .mcap file")
    repair.add_argument(
        "--out", metavar="FILE", type=_FileName, help="the repaired file (default: LOG with .repaired.mcap)"
    )
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    kind = "note" if issubclass(category, ScenarioNote) else "warning"
    print(f"sm-drake: {kind}: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    warnings.showwarning = _show_warning
    stdout, sys.stdout = sys.stdout, _GuardedStdout(sys.stdout)
    try:
        code = _main(args)
        sys.stdout.flush()
        return code
    except _StdoutError as error:
        # Point the descriptor at /dev/null so that the interpreter's last flush finds no closed pipe.
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), stdout.fileno())
        print(
            f"sm-drake: cannot write the standard output ({error.strerror}); what the command wrote to "
            "files is complete",
            file=sys.stderr,
        )
        return EXIT_IO
    finally:
        sys.stdout = stdout


def _LogValid(args) -> str:
    """What a stopped run's message says of its log: that it is valid up to there, unless there is none."""
    return "" if getattr(args, "no_log", False) else "; the log is valid up to there"


def _main(args) -> int:
    try:
        if args.command == "model":
            poses = args.poses or (PUMA560_POSES_URL if args.model == PUMA560_URL else None)
            print(model_summary(args.model, poses))
            return 0
        if args.command == "run":
            return _run(args)
        if args.command == "plan":
            return _plan(args)
        if args.command == "repair":
            return _repair(args)
        if args.command == "figures":
            return _figures(args)
        if args.command == "layout":
            return _layout(args)
        if args.command == "bench":
            return _bench(args)
        if args.command == "montecarlo":
            return _montecarlo(args)
    except (
        ModelError,
        ScenarioError,
        LogExistsError,
        OutputError,
        ClusterError,
        RepairError,
        LogReadError,
        PlanError,
        LiveViewError,
    ) as error:
        print(f"sm-drake: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except _StdoutError:
        raise  # main() says it: the run's files are whole
    except LogWriteError as error:
        print(f"sm-drake: {error}", file=sys.stderr)
        return EXIT_IO
    except OSError as error:  # an output folder that cannot be made, a full disk, no permission
        where = f": {error.filename}" if error.filename else ""
        print(f"sm-drake: error: cannot write an output: {error.strerror or error}{where}", file=sys.stderr)
        return EXIT_USAGE
    except TrappedError as error:
        print(f"sm-drake: {error}{_LogValid(args)}", file=sys.stderr)
        return EXIT_TRAPPED
    except IntegrationError as error:
        print(f"sm-drake: {error}{_LogValid(args)}", file=sys.stderr)
        return EXIT_FAULT
    except NonFiniteError as error:
        print(f"sm-drake: stopped: {error}{_LogValid(args)}", file=sys.stderr)
        return EXIT_FAULT
    except (KeyboardInterrupt, _StopRequestedError) as stop:
        word = "terminated" if getattr(stop, "signum", signal.SIGINT) == signal.SIGTERM else "interrupted"
        watched = getattr(args, "watched_log", None)  # (the run's log, how it was before the run)
        wrote = watched is not None and _FileState(watched[0]) != watched[1]
        what = "the log was closed and is valid up to here" if wrote else "nothing was left half-written"
        print(f"\nsm-drake: {word}; {what}", file=sys.stderr)
        return 143 if word == "terminated" else 130
    return 0


def _FileState(path: Path):
    """What tells a file written since: (inode, modification time, size), or None if it does not exist."""
    try:
        stat = path.stat()
    except OSError:
        return None
    return stat.st_ino, stat.st_mtime_ns, stat.st_size


def _Watch(args, log: Path | None) -> None:
    """Remembers the run's log as it is now, so that an interrupt says whether the run wrote it."""
    if log is not None:
        args.watched_log = (log, _FileState(log))


class _StopRequestedError(Exception):
    """SIGTERM or Ctrl-C during a run: raised between two steps, so every ``finally`` runs."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _StopOnSignal:
    """Turns SIGTERM and SIGINT into a request the run honours at its next progress report.

    Raising from the signal handler itself could land inside a callback that
    Drake or a C extension runs and cannot pass an exception through; the
    progress report runs in plain Python between two 0.1 s steps. A second
    signal acts at once (the default handlers are back).
    """

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        for signum in (signal.SIGTERM, signal.SIGINT):
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def _handle(self, signum, frame):
        self.signum = signum
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def check(self):
        if self.signum is not None:
            raise _StopRequestedError(self.signum)

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        return False


def _montecarlo(args) -> int:
    from sm_drake.diagram import ValidateScenario
    from sm_drake.studies.montecarlo import CheckStudy, RunStudy

    CheckStudy(args.runs, args.seed, args.scheduler, args.workers)
    scenario = LoadScenario(args.scenario, args.overrides)
    ValidateScenario(scenario)
    print(f"sm-drake montecarlo: {args.runs} runs...", file=sys.stderr)

    def progress(done, runs):
        print(f"  completed {done} of {runs}", file=sys.stderr, flush=True)

    with _StopOnSignal() as stop:  # acted on within RunStudy's poll period, the cluster closed
        study = RunStudy(
            scenario,
            args.runs,
            seed=args.seed,
            address=args.scheduler,
            workers=args.workers,
            progress=progress,
            poll=stop.check,
        )
    print(study.format())
    return 0


def _bench(args) -> int:
    from sm_drake.studies.bench import RunBenchmarks
    from sm_drake.studies.bench_report import Markdown, WriteReport

    print("sm-drake bench: measuring (about 2 minutes; --quick about 10 s)...", file=sys.stderr)
    report = RunBenchmarks(quick=args.quick)
    json_path, md_path = WriteReport(report, args.out)
    print(Markdown(report))
    print(f"wrote {json_path} and {md_path}")
    return 0


def _figures(args) -> int:
    from sm_drake.studies.figures import DrawFigures

    log = Path(args.log)
    out = Path(args.out) if args.out else log.with_name(log.stem + "_figures")
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out} is a file; expected a folder for the figures")
    drawn_before = sorted(
        p.name for p in (out / "index.html", *out.glob("fig[0-9][0-9]_*.png")) if p.exists()
    )
    if drawn_before and not args.overwrite:
        names = ", ".join(drawn_before[:2]) + (" ..." if len(drawn_before) > 2 else "")
        raise LogExistsError(
            f"{out} already holds {names}; pass --overwrite to replace them, or choose another --out"
        )
    paths = DrawFigures(log, out)  # reads the whole log before it makes or writes anything
    print(f"wrote {len(paths) - 1} figures and {paths[-1]}")
    return 0


def _layout(args) -> int:
    log = Path(args.log)
    out = Path(args.out) if args.out else log.with_name(log.stem + ".layout.json")
    CheckOutputs(out, overwrite=args.overwrite, inputs=[log])
    panels = _WriteLayout(log, out)
    print(f"wrote {out}: {panels} panels (in Foxglove: Layouts, Import from file)")
    return 0


def _repair(args) -> int:
    log = Path(args.log)
    out = Path(args.out) if args.out else log.with_name(log.stem + ".repaired.mcap")
    report = RepairMcapLog(log, out)
    if report.complete:
        print(f"{log} was complete; copied {report.messages} messages to {out}")
    else:
        last = "none" if report.last_log_time is None else f"t = {report.last_log_time / 1e9:.3f} s"
        print(f"recovered {report.messages} messages up to {last} from {log} into {out}")
    return 0


def _plan(args) -> int:
    scenario = LoadScenario(args.scenario, args.overrides)
    live = _Live(args)  # its options checked before any file
    out = Path(args.out or Path("logs") / f"{scenario.name}.plan.mcap")
    layout = _LayoutPath(args, out)
    CheckOutputs(out, args.csv, layout, overwrite=args.overwrite, inputs=_ScenarioFile(args))
    with LockOutputs(out, args.csv, layout):
        _Watch(args, PartialPath(out))
        return _make_plan(args, scenario, out, live, layout)


def _make_plan(args, scenario, out: Path, live: LiveView | None, layout: Path | None) -> int:
    from sm_drake.plan.check import RemedyHint
    from sm_drake.plan.offline import MakePlan
    from sm_drake.run.summary import summarize

    progress = _Progress(*_LambdaRange(scenario))
    with _StopOnSignal() as stop:

        def report(t, lam):
            stop.check()
            progress(t, lam)

        try:
            plan, result = MakePlan(
                scenario,
                out=out,
                csv_path=args.csv,
                overwrite=args.overwrite,
                progress=report,
                live=live,
            )
        except LogWriteError:
            print("\nsm-drake: no plan written", file=sys.stderr)
            raise
        except (TrappedError, NonFiniteError, IntegrationError, _StopRequestedError, KeyboardInterrupt):
            print(f"\nsm-drake: no plan written; the offline run's log: {PartialPath(out)}", file=sys.stderr)
            raise
        finally:
            progress.close()
    print(summarize(result).format("sm-drake plan (offline)"))
    print(plan.format())
    print(f"  plan: {out}" + (f" and {args.csv}" if args.csv else ""))
    _ReportLayout(out, layout)
    if not plan.passed:
        failures = "; ".join(plan.failures())
        print(f"sm-drake: the plan failed its check: {failures}{RemedyHint(plan)}", file=sys.stderr)
        return EXIT_PLAN_FAILED
    return 0


def _open_loop(args, scenario, plan, log_path, live: LiveView | None, layout: Path | None) -> int:
    """run --plan FILE --open-loop: the plan's qdot_d to the joint controller, no scheme."""
    from sm_drake.plan.execution import ReplayOpenLoop

    progress = None
    with _StopOnSignal() as stop:

        def report(t, end):
            nonlocal progress
            stop.check()
            progress = progress or _Progress(0.0, end, label="t of the plan")
            progress(t, t)

        try:
            replay = ReplayOpenLoop(
                plan, scenario, log_path=log_path, overwrite=args.overwrite, progress=report, live=live
            )
        finally:
            if progress is not None:
                progress.close()
    print(f"sm-drake run --open-loop: {scenario.name}, plan {plan.source}")
    print(replay.comparison.format())
    print(f"  wall time {replay.wall_time:.2f} s")
    if log_path is not None:
        print(f"  log: {log_path}")
    _ReportLayout(log_path, layout)
    return 0


def _ReportLayout(log: Path | None, layout: Path | None) -> None:
    """With --layout: writes the log's layout beside it after the run and says so."""
    if layout is not None:
        _WriteLayout(log, layout)
        print(f"  layout: {layout}")


def _run(args) -> int:
    from sm_drake.plan.file import LoadPlan

    plan = LoadPlan(args.plan) if args.plan else None
    if plan is not None and args.scenario is None:  # the plan's own scenario, --set on top
        scenario = plan.scenario
        for override in args.overrides:
            scenario = apply_override(scenario, override)
    else:
        scenario = LoadScenario(args.scenario or DEFAULT_SCENARIO, args.overrides)
    if args.print_scenario:
        print(DumpScenario(scenario), end="")
        return 0
    mode = ".open_loop" if args.open_loop else ".hybrid" if args.plan else ""
    log_path = None if args.no_log else Path(args.out or Path("logs") / f"{scenario.name}{mode}.mcap")
    if args.open_loop and not args.plan:
        raise ScenarioError("--open-loop replays a plan: give it with --plan FILE")
    if args.open_loop and (args.meshcat or args.html):
        raise ScenarioError("--meshcat and --html draw the scheme's runs; leave them out with --open-loop")
    live = _Live(args)  # its options checked before any file
    layout = _LayoutPath(args, log_path)
    _Watch(args, log_path)
    if args.open_loop:
        CheckOutputs(log_path, layout, overwrite=args.overwrite, inputs=[args.plan, *_ScenarioFile(args)])
        with LockOutputs(log_path, layout):
            return _open_loop(args, scenario, plan, log_path, live, layout)
    html = Path(args.html) if args.html else None
    CheckOutputs(log_path, html, layout, overwrite=args.overwrite, inputs=[args.plan, *_ScenarioFile(args)])
    with LockOutputs(log_path, html, layout):
        return _run_scheme(args, scenario, plan, log_path, html, live, layout)


def _run_scheme(
    args, scenario, plan, log_path: Path | None, html: Path | None, live: LiveView | None, layout: Path | None
) -> int:
    """run, online or hybrid: the scheme on the plant, its summary and exit code."""
    from sm_drake.plan.execution import ExecuteHybrid
    from sm_drake.run.checks import CheckRun
    from sm_drake.run.simulate import simulate
    from sm_drake.run.summary import summarize

    meshcat = None
    if args.meshcat or html is not None:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
        print(f"meshcat: {meshcat.web_url()}", file=sys.stderr)
    progress = _Progress(*_LambdaRange(scenario))
    comparison = None
    with _StopOnSignal() as stop:

        def report(t, lam):
            stop.check()
            progress(t, lam)

        options = dict(
            progress=report, log_path=log_path, overwrite=args.overwrite, meshcat=meshcat, live=live
        )
        try:
            if plan is None:
                result = simulate(scenario, **options)
            else:
                result, comparison = ExecuteHybrid(plan, scenario, **options)
        except (TrappedError, NonFiniteError, IntegrationError, _StopRequestedError, KeyboardInterrupt):
            if html is not None:  # the run began and was stopped: its replay up to there
                _WritePage(html, meshcat)
                print(f"sm-drake: replay page up to the stop: {html}", file=sys.stderr)
            raise
        finally:
            progress.close()
    if html is not None:
        _WritePage(html, meshcat)
    summary = summarize(result)
    print(summary.format("sm-drake run" if plan is None else "sm-drake run --plan (hybrid)"))
    if comparison is not None:
        print(comparison.format())
    if log_path is not None:
        print(f"  log: {log_path}")
    _ReportLayout(log_path, layout)
    if html is not None:
        print(f"  replay page: {html}")
    if args.meshcat and sys.stdin.isatty():
        # The server lives as long as this process: keep it for the replay.
        input(f"  meshcat replay at {meshcat.web_url()}; press Enter to quit ")
    if not result.completed:
        return EXIT_INCOMPLETE
    outside = [check.format() for check in CheckRun(result, summary) if not check.passed]
    if outside:  # completed is not success when a limit was broken beyond its band
        print(f"sm-drake: the task completed outside its limits: {'; '.join(outside)}", file=sys.stderr)
        return EXIT_OUTSIDE_LIMITS
    return 0


def _AddLiveOptions(parser) -> None:
    parser.add_argument(
        "--foxglove",
        action="store_true",
        help="stream every channel of the log live to the Foxglove app over foxglove-sdk's WebSocket "
        "server (prints its URL: in the app, Open connection, Foxglove WebSocket)",
    )
    parser.add_argument(
        "--host",
        type=_Host,
        metavar="ADDRESS",
        help=f"with --foxglove: the address (or host name) the server listens on (default: {LiveView.host}, "
        "this machine only; 0.0.0.0 every interface: anyone on the network can then watch the run)",
    )
    parser.add_argument(
        "--port", type=_Port, help=f"with --foxglove: the server's port (default: {LiveView.port})"
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="with --foxglove: pace the run to simulated time (default: as fast as it computes)",
    )


def _AddLayoutOption(parser) -> None:
    parser.add_argument(
        "--layout",
        action="store_true",
        help="also write the log's Foxglove layout beside it (LOG with .layout.json; see sm-drake layout)",
    )


def _LayoutPath(args, log: Path | None) -> Path | None:
    """The layout file --layout writes beside ``log`` (None without --layout)."""
    if not args.layout:
        return None
    if log is None:
        raise ScenarioError("--layout writes the log's layout beside it: leave out --no-log")
    return log.with_name(log.stem + ".layout.json")


def _WriteLayout(log: Path, out: Path) -> int:
    """Writes the Foxglove layout of ``log`` to ``out``, whole; returns its panel count."""
    import json

    from sm_drake.log.foxglove_layout import LayoutOf

    layout = LayoutOf(ReadSignalLog(log, first=True))  # read before anything is written
    WriteWhole(out, json.dumps(layout, indent=2) + "\n")
    return len(layout["configById"])


def _Live(args) -> LiveView | None:
    """The command's live view, if --foxglove."""
    if not args.foxglove and (args.realtime or args.port is not None or args.host is not None):
        raise ScenarioError("--host, --port and --realtime set the live view: give them with --foxglove")
    if not args.foxglove:
        return None
    port = LiveView.port if args.port is None else args.port
    host = LiveView.host if args.host is None else args.host
    _CheckListening(host)
    return LiveView(host=host, port=port, realtime=args.realtime, announce=_AnnounceLive)


def _AnnounceLive(url: str) -> None:
    print(f"foxglove: {url} (in the Foxglove app: Open connection, Foxglove WebSocket)", file=sys.stderr)


_HOST_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)\Z")


def _Host(text: str) -> str:
    """--host: an IPv4 or IPv6 address, or a host name (letters, digits and -, in labels of 1 to 63)."""
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        pass
    name = text[:-1] if text.endswith(".") else text
    numbers = name.replace(".", "").isdigit()  # 1.2.3 is no address, and no name either
    if 0 < len(name) <= 253 and not numbers and all(_HOST_LABEL.match(part) for part in name.split(".")):
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not an address or a host name (e.g. 127.0.0.1, 0.0.0.0)")


def _CheckListening(host: str) -> None:
    """Whether the server can listen on ``host``: it names an address of this machine (any free port
    tried; nothing is kept open). Refused in one line, before any file is written."""
    try:
        addresses = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as error:
        raise ScenarioError(f"--host {host}: no such host ({error})") from None
    reason = None
    for family, kind, protocol, _, address in addresses:
        try:
            with socket.socket(family, kind, protocol) as probe:
                probe.bind(address)
            return
        except OSError as error:
            reason = error.strerror or str(error)
    raise ScenarioError(
        f"--host {host}: not an address of this machine, the server cannot listen there ({reason})"
    )


def _Port(text: str) -> int:
    """--port: a TCP port, 0 (any free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0 to 65535)") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (0 to 65535)")
    return port


def _WritePage(html: Path, meshcat) -> None:
    """Meshcat's self-contained replay page, written whole."""
    WriteWhole(html, meshcat.StaticHtml())


def _LambdaRange(scenario) -> tuple[float, float]:
    """The scenario's path's lambda range, for the progress line."""
    from sm_drake.blocks.path_source import MakePath

    path = MakePath(scenario.path)
    return path.lambda_start, path.lambda_end


class _Progress:
    """A progress bar on simulated time and a quantity (lambda, or time), on stderr.

    On a terminal it redraws one line; otherwise (a log, CI) it prints a line
    at every tenth of the way.
    """

    def __init__(self, lambda_start: float, lambda_end: float, stream=None, label: str = "lambda"):
        self._start, self._end, self._label = lambda_start, lambda_end, label
        self._stream = stream or sys.stderr
        self._live = self._stream.isatty()
        self._next = 0.1
        self._wall = time.perf_counter()

    def __call__(self, t: float, lam: float) -> None:
        span = self._end - self._start
        fraction = min(1.0, max(0.0, (lam - self._start) / span)) if span > 0 else 1.0
        wall = time.perf_counter() - self._wall
        where = f"{self._label} = {lam:5.3f} / {self._end:.3f}"
        text = f"t = {t:6.2f} s  {where}  ({fraction:4.0%})  wall {wall:5.1f} s"
        if self._live:
            filled = int(30 * fraction)
            print(f"\r  [{'#' * filled}{'.' * (30 - filled)}] {text}", end="", file=self._stream, flush=True)
        elif fraction >= self._next - 1e-9:
            print(f"  {text}", file=self._stream, flush=True)
            while fraction >= self._next - 1e-9:
                self._next += 0.1

    def close(self) -> None:
        if self._live:
            print(file=self._stream)


def model_summary(source: str, poses_source: str | None = None) -> str:
    """A human-readable summary of the robot model in ``source``."""
    from sm_drake.robot.kinematics import RobotKinematics

    plant, instance = MakePlant(source)
    lines = [f"model {plant.GetModelInstanceName(instance)!r} from {source}"]
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    mass = sum(body.default_mass() for body in bodies)
    lines.append(
        f"  {plant.num_positions(instance)} positions, {plant.num_actuators(instance)} actuators, "
        f"{len(bodies)} bodies, {mass:.3f} kg in all"
    )
    lines.append("")
    lines.append(
        f"  {'joint':<10} {'lower':>8} {'upper':>8} {'damping':>8} {'effort':>7} "
        f"{'gear':>8} {'rotor':>9} {'reflected':>9}"
    )
    lines.append(
        f"  {'':<10} {'rad':>8} {'rad':>8} {'N m s':>8} {'N m':>7} {'':>8} {'kg m2':>9} {'kg m2':>9}"
    )
    actuators = {
        plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
        for i in plant.GetJointActuatorIndices(instance)
    }
    joint_names = []
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() != 1:
            continue
        joint_names.append(joint.name())
        actuator = actuators.get(joint.name())
        effort = f"{actuator.effort_limit():7.1f}" if actuator else f"{'-':>7}"
        gear = actuator.default_gear_ratio() if actuator else 1.0
        rotor = actuator.default_rotor_inertia() if actuator else 0.0
        lines.append(
            f"  {joint.name():<10} {joint.position_lower_limits()[0]:8.4f} "
            f"{joint.position_upper_limits()[0]:8.4f} {joint.default_damping_vector()[0]:8.4f} "
            f"{effort} {gear:8.4f} {rotor:9.2e} {rotor * gear**2:9.4f}"
        )
    joint_frames = set()
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        joint_frames |= {joint.frame_on_parent().index(), joint.frame_on_child().index()}
    frames = sorted(
        plant.get_frame(i).name()
        for i in plant.GetFrameIndices(instance)
        if not plant.get_frame(i).is_body_frame() and i not in joint_frames
    )
    lines.append("")
    lines.append(f"  frames: {', '.join(frames)}")

    if poses_source is not None:
        poses = LoadNamedPoses(poses_source)
        lower = plant.GetPositionLowerLimits()
        upper = plant.GetPositionUpperLimits()
        lines.append("  named poses (rad):")
        for name, q in poses.items():
            if len(q) != plant.num_positions(instance):
                raise ModelError(
                    f"{poses_source}: pose {name!r} has {len(q)} angles; "
                    f"the model has {plant.num_positions(instance)} positions"
                )
            inside = "" if np.all((lower <= q) & (q <= upper)) else "   (outside the joint limits)"
            lines.append(f"    {name:<4} {np.array2string(q, precision=4, separator=', ')}{inside}")
        if "q0" in poses and plant.HasFrameNamed(PUMA560_TCP_FRAME, instance):
            kinematics = RobotKinematics(
                plant, instance, tcp_frame=PUMA560_TCP_FRAME, task_joints=joint_names
            )
            kinematics.set_positions(poses["q0"])
            p = kinematics.tcp_position()
            lines.append("")
            lines.append(f"  at q0: tcp p = {np.array2string(p, precision=4, separator=', ')} m")
            axis = np.array2string(kinematics.tool_axis(), precision=4, separator=", ")
            lines.append(f"         tool axis = {axis}, beta = {kinematics.beta() * 1e3:.2f} mrad")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
