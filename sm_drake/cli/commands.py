"""The ``sm-drake`` command's subcommands, and the exit code each way they end gives (:func:`Execute`).

The light entry point (:func:`sm_drake.cli.main`) imports this module once it
holds Ctrl-C off. :func:`Execute` parses the arguments
(:mod:`sm_drake.cli.parser`), runs one subcommand, and turns every error a
subcommand can end with into one line and its exit code
(:mod:`sm_drake.cli.exits`). Each subcommand is one short function here; the
work is done by library functions that tests and tools call directly.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from sm_drake.cli.exits import (
    EXIT_FAULT,
    EXIT_INCOMPLETE,
    EXIT_IO,
    EXIT_OUTSIDE_LIMITS,
    EXIT_PLAN_FAILED,
    EXIT_TRAPPED,
    EXIT_USAGE,
    SignalExit,
)
from sm_drake.cli.live_options import LiveViewOf
from sm_drake.cli.model_summary import model_summary
from sm_drake.cli.parser import MakeParser
from sm_drake.cli.terminal import (
    GuardedStdout,
    Progress,
    RaiseOnSignal,
    ShowWarning,
    StdoutError,
    StopOnSignal,
    StopRequestedError,
)
from sm_drake.errors import SmDrakeError
from sm_drake.files import CheckOutputs, LockOutputs, LogExistsError, NewPartial, OutputError, WriteWhole
from sm_drake.load import LoadScenario, scenario_path
from sm_drake.log.live import LiveView, LiveViewError
from sm_drake.log.mcap_log import LogWriteError
from sm_drake.log.mcap_reader import LogReadError, ReadSignalLog
from sm_drake.log.mcap_repair import RepairError, RepairMcapLog
from sm_drake.plan.plan import PlanError
from sm_drake.robot.models import (
    PUMA560_POSES_URL,
    PUMA560_URL,
    ModelError,
)
from sm_drake.run.simulate import IntegrationError, NonFiniteError, TrappedError
from sm_drake.scenario import DEFAULT_SCENARIO, DumpScenario, ScenarioError, apply_override
from sm_drake.studies.montecarlo import ClusterError


def _InputFiles(args, scenario=None) -> list[str]:
    """The files a command reads, as inputs no output may be: the scenario file (the packaged
    default too, when ``--scenario`` is left out and no plan gives the scenario), the plan, and
    the robot's model file when it is a file."""
    files = []
    name = getattr(args, "scenario", None)
    if name is None and not getattr(args, "plan", None):
        name = DEFAULT_SCENARIO
    if name is not None:
        files.append(scenario_path(name))
    if getattr(args, "plan", None):
        files.append(Path(args.plan))
    model = getattr(getattr(scenario, "robot", None), "model", None)
    if isinstance(model, str) and "://" not in model:
        files.append(Path(model))
    return [str(path) for path in files if path.is_file()]


def Execute(argv: Sequence[str] | None = None) -> int:
    """The command with ``argv`` (default: ``sys.argv[1:]``): its exit code."""
    args = MakeParser().parse_args(argv)
    warnings.showwarning = ShowWarning
    stdout, sys.stdout = sys.stdout, GuardedStdout(sys.stdout)
    try:
        code = _Dispatch(args)
        sys.stdout.flush()
        return code
    except StdoutError as error:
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


def _Dispatch(args) -> int:
    """Runs ``args.command``; every way it can end is one line (or none) and an exit code."""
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
    except StdoutError:
        raise  # Execute says it: the run's files are whole
    except (LogWriteError, AfterRunError) as error:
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
    except (KeyboardInterrupt, StopRequestedError) as stop:
        word, code = SignalExit(getattr(stop, "signum", signal.SIGINT))
        watched = getattr(args, "watched_log", None)  # (the run's log, how it was before the run)
        wrote = watched is not None and _FileState(watched[0]) != watched[1]
        what = "the log was closed and is valid up to here" if wrote else "nothing was left half-written"
        print(f"\nsm-drake: {word}; {what}", file=sys.stderr)
        return code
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


def _montecarlo(args) -> int:
    from sm_drake.diagram import ValidateScenario
    from sm_drake.studies.montecarlo import CheckStudy, RunStudy

    CheckStudy(args.runs, args.seed, args.scheduler, args.workers)
    scenario = LoadScenario(args.scenario, args.overrides)
    ValidateScenario(scenario)

    def progress(done, runs):  # said once the cluster is up: a cluster that fails is one line alone
        if done == 0:
            print(f"sm-drake montecarlo: {runs} runs...", file=sys.stderr, flush=True)
        else:
            print(f"  completed {done} of {runs}", file=sys.stderr, flush=True)

    with StopOnSignal() as stop:  # acted on within RunStudy's poll period, the cluster closed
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
    from sm_drake.studies.bench_report import Markdown, ReportPaths, WriteReport

    paths = ReportPaths(args.out)
    CheckOutputs(*paths, overwrite=args.overwrite)  # before minutes of measuring, not after
    with LockOutputs(*paths):
        print("sm-drake bench: measuring (about 2 minutes; --quick about 10 s)...", file=sys.stderr)
        report = RunBenchmarks(quick=args.quick)
        print(Markdown(report))  # the figures shown first: kept on the terminal if the files fail
        done = "the measuring ended (its report is above)"
        json_path, md_path = _AfterRun(Path(args.out), WriteReport, report, args.out, done=done)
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
    with RaiseOnSignal():  # a stop leaves every figure whole: as it was, or as drawn
        paths = DrawFigures(log, out)  # reads the whole log before it makes or writes anything
    print(f"wrote {len(paths) - 1} figures and {paths[-1]}")
    # The command ends here: every object so far is left out of the garbage collector's last pass
    # at exit (a walk over the log's, matplotlib's and Drake's objects, 0.2 s), freed with the process.
    gc.freeze()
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
    live = LiveViewOf(args)  # its options checked before any file
    out = Path(args.out or Path("logs") / f"{scenario.name}.plan.mcap")
    layout = _LayoutPath(args, out)
    CheckOutputs(out, args.csv, layout, overwrite=args.overwrite, inputs=_InputFiles(args, scenario))
    with LockOutputs(out, args.csv, layout):
        partial = NewPartial(out)  # the offline run's log, renamed to out once its plan is written
        _Watch(args, partial)
        try:
            return _make_plan(args, scenario, out, partial, live, layout)
        finally:
            if partial.is_file() and partial.stat().st_size == 0:  # the offline run never began its log
                partial.unlink()


def _make_plan(args, scenario, out: Path, partial: Path, live: LiveView | None, layout: Path | None) -> int:
    from sm_drake.plan.offline import MakePlan
    from sm_drake.plan.requirements import RemedyHint
    from sm_drake.run.summary import summarize

    progress = Progress(*_LambdaRange(scenario))
    with StopOnSignal() as stop:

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
                partial=partial,
            )
        except LogWriteError:
            print("\nsm-drake: no plan written", file=sys.stderr)
            raise
        except (TrappedError, NonFiniteError, IntegrationError, StopRequestedError, KeyboardInterrupt):
            kept = f"; the offline run's log: {partial}" if partial.exists() else ""
            print(f"\nsm-drake: no plan written{kept}", file=sys.stderr)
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
    with StopOnSignal() as stop:

        def report(t, end):
            nonlocal progress
            stop.check()
            progress = progress or Progress(0.0, end, label="t of the plan")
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


class AfterRunError(SmDrakeError, OSError):
    """An output written after the run (the replay page, the layout) could not be: none of it is left,
    and what the run wrote before (its log) is whole."""


def _AfterRun(path: Path, write, *args, done: str = "the run ended"):
    """``write(*args)``, which writes ``path`` after the run: its OSError an :class:`AfterRunError`."""
    try:
        return write(*args)
    except OSError as error:
        raise AfterRunError(
            f"{done}, but {path} could not be written ({error.strerror or error}); none of it was "
            "left, and what was written before it is whole"
        ) from None


def _ReportLayout(log: Path | None, layout: Path | None) -> None:
    """With --layout: writes the log's layout beside it after the run and says so."""
    if layout is not None:
        _AfterRun(layout, _WriteLayout, log, layout)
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
    live = LiveViewOf(args)  # its options checked before any file
    layout = _LayoutPath(args, log_path)
    _Watch(args, log_path)
    if args.open_loop:
        CheckOutputs(log_path, layout, overwrite=args.overwrite, inputs=_InputFiles(args, scenario))
        with LockOutputs(log_path, layout):
            return _open_loop(args, scenario, plan, log_path, live, layout)
    html = Path(args.html) if args.html else None
    CheckOutputs(log_path, html, layout, overwrite=args.overwrite, inputs=_InputFiles(args, scenario))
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
    progress = Progress(*_LambdaRange(scenario))
    comparison = None
    with StopOnSignal() as stop:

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
        except (TrappedError, NonFiniteError, IntegrationError, StopRequestedError, KeyboardInterrupt):
            if html is not None:  # the run began and was stopped: its replay up to there
                try:
                    _WritePage(html, meshcat)
                    print(f"sm-drake: replay page up to the stop: {html}", file=sys.stderr)
                except AfterRunError as error:  # said, and the stop is the command's end
                    print(f"sm-drake: {error}", file=sys.stderr)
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


def _WritePage(html: Path, meshcat) -> None:
    """Meshcat's self-contained replay page, written whole after the run."""
    _AfterRun(html, WriteWhole, html, meshcat.StaticHtml())


def _LambdaRange(scenario) -> tuple[float, float]:
    """The scenario's path's lambda range, for the progress line."""
    from sm_drake.blocks.path_source import MakePath

    path = MakePath(scenario.path)
    return path.lambda_start, path.lambda_end
