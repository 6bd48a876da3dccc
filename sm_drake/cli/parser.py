"""The ``sm-drake`` command's parser (:func:`MakeParser`) and the types of its arguments."""

from __future__ import annotations

import argparse
import os

from sm_drake import __version__
from sm_drake.cli.exits import EXIT_USAGE
from sm_drake.cli.live_options import AddLiveOptions
from sm_drake.load import available_scenarios
from sm_drake.robot.models import PUMA560_URL
from sm_drake.scenario import DEFAULT_SCENARIO


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error in one line like every other refusal (exit 2)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"sm-drake: error: {message} (see {self.prog} --help)\n")


def _FileName(text: str) -> str:
    """An output file's name: not one that names a folder (``logs/``)."""
    if text.endswith(("/", os.sep)) or text in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"{text!r} names a folder; expected a file name")
    return text


def MakeParser() -> argparse.ArgumentParser:
    """The parser of every subcommand, in the order ``--help`` lists them."""
    parser = _Parser(
        prog="sm-drake",
        description=(
            "Integrated sliding-mode robot tracking (Gracia, Garelli & Sala, 2013) in Drake: "
            "speed auto-regulation, path conditioning and redundancy resolution."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sm-drake {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _AddModel(commands)
    _AddRun(commands)
    _AddPlan(commands)
    _AddFigures(commands)
    _AddBench(commands)
    _AddMonteCarlo(commands)
    _AddLayout(commands)
    _AddRepair(commands)
    return parser


def _AddModel(commands) -> None:
    """``sm-drake model``."""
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


def _AddRun(commands) -> None:
    """``sm-drake run``: online, hybrid (``--plan``) or open loop (``--open-loop``)."""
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
            "+ 5 % after the transient; the line on stderr says which), 130/143/129 on Ctrl-C/SIGTERM/SIGHUP."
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
    AddLiveOptions(run)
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


def _AddPlan(commands) -> None:
    """``sm-drake plan``: offline execution."""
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
    AddLiveOptions(plan)
    _AddLayoutOption(plan)


def _AddFigures(commands) -> None:
    """``sm-drake figures``."""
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


def _AddBench(commands) -> None:
    """``sm-drake bench``."""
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
    bench.add_argument("--overwrite", action="store_true", help="replace an existing bench.json and bench.md")


def _AddMonteCarlo(commands) -> None:
    """``sm-drake montecarlo``."""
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


def _AddLayout(commands) -> None:
    """``sm-drake layout``."""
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


def _AddRepair(commands) -> None:
    """``sm-drake repair``."""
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


def _AddLayoutOption(parser) -> None:
    parser.add_argument(
        "--layout",
        action="store_true",
        help="also write the log's Foxglove layout beside it (LOG with .layout.json; see sm-drake layout)",
    )
