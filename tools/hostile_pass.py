"""A hostile pass over the command line: invocations a careless or adversarial user might type.

Each case runs ``python -m sm_drake ...`` in a fresh folder that also holds
a file the case must not touch, and is held to the README's contract: an
exit code from its table; for bad input (2) exactly one stderr line, and no
file written; never a traceback; files that existed before unchanged unless
the case says ``--overwrite``; a log left behind valid (it reads whole,
CRCs checked); done within the case's time bound. The cases are other than
those of tests/test_hostile_inputs.py and tests/test_outputs.py; a breach is a
defect to fix at its cause.

    .venv/bin/python tools/hostile_pass.py            # all cases, about 3 minutes on 2 cores
    .venv/bin/python tools/hostile_pass.py -k figures # the cases whose name holds "figures"
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader

from sm_drake.cli.exits import EXIT_CODES

SHORT = "simulation.duration_max=0.3"


@dataclass
class Case:
    name: str
    args: list[str]
    expect: set[int]  # the exit codes this case may end with
    files: dict[str, bytes] = field(default_factory=dict)  # written into the folder first
    fifos: list[str] = field(default_factory=list)  # named pipes made in the folder first
    timeout: float = 120.0
    setup: Callable[[Path], None] | None = None  # makes more of the folder first (links, logs)
    keep: list[str] = field(default_factory=list)  # files left as they were even with --overwrite
    env: dict[str, str] = field(default_factory=dict)  # more of the command's environment
    close: int | None = None  # a standard descriptor the command starts with closed


_HELD: list = []  # what a case's setup keeps open while the case runs (a listening socket)


def _ScenarioLinks(folder: Path) -> None:
    """my.yaml (a packaged scenario's copy), hl.mcap a hard link to it, sl.mcap a symbolic one."""
    from sm_drake.load import scenario_path

    (folder / "my.yaml").write_bytes(scenario_path("arm4r_flower").read_bytes())
    os.link(folder / "my.yaml", folder / "hl.mcap")
    (folder / "sl.mcap").symlink_to("my.yaml")


def _KilledLog(folder: Path) -> None:
    """p.mcap.partial: an MCAP log without its footer, as a killed run leaves it."""
    from mcap.writer import Writer

    with open(folder / "p.mcap.partial", "wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start(profile="", library="hostile pass")
        channel = writer.register_channel("/x", "json", writer.register_schema("s", "jsonschema", b"{}"))
        for i in range(3):
            writer.add_message(channel, i, b"{}", i)


def _SilentServer(folder: Path) -> None:
    """A TCP port that accepts and never answers, at 127.0.0.1:18799 for the case."""
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 18799))
    server.listen(8)
    _HELD.append(server)


def _SecondPass() -> list[Case]:
    """Outputs by file identity, helper names, streams, bounded waits: the second pass's cases."""
    user_helpers = {"r.layout.json.partial": b"mine", ".r.mcap.lock": b"mine too"}
    plane = "path_conditioning.constraints=[!Plane {name: w, normal: [5e-324, 0, 0], offset: 0.3, K: 0.03}]"
    return [
        Case(
            "run onto a hard link of its scenario",
            ["run", "--scenario", "my.yaml", "--out", "hl.mcap", "--overwrite", "--set", SHORT],
            {2},
            setup=_ScenarioLinks,
            keep=["my.yaml"],
        ),
        Case(
            "run onto a symbolic link of its scenario",
            ["run", "--scenario", "my.yaml", "--out", "sl.mcap", "--overwrite", "--set", SHORT],
            {2},
            setup=_ScenarioLinks,
            keep=["my.yaml"],
        ),
        Case(
            "repair of X.partial into X",
            ["repair", "p.mcap.partial", "--out", "p.mcap"],
            {0},
            setup=_KilledLog,
            keep=["p.mcap.partial"],
        ),
        Case(
            "a user's X.partial and .X.lock beside the outputs",
            ["run", "--out", "r.mcap", "--layout", "--set", SHORT],
            {1},
            user_helpers,
            keep=list(user_helpers),
        ),
        Case("a 251-byte log name", ["run", "--out", "n" * 246 + ".mcap", "--set", SHORT], {1}),
        Case("a plane normal of 5e-324", ["run", "--no-log", "--set", plane], {2}),
        Case("a NUL byte in the name", ["run", "--no-log", "--set", r'name="a\0b"'], {2}),
        Case("a NUL byte in the model's name", ["run", "--no-log", "--set", r'robot.model="a\0b.urdf"'], {2}),
        Case(
            "a newline in a --set value",
            ["run", "--no-log", "--set", "simulation.duration_max=0.3\nx: 1"],
            {2},
        ),
        # W holds lambda at the very start: still for 0.05 s with a constraint active, a trap as defined.
        Case(
            "a trap time shorter than the start",
            ["run", "--no-log", "--set", "simulation.trap_time=0.05"],
            {4},
        ),
        Case(
            "a non-ASCII log name on an ASCII stdout",
            ["run", "--out", "é.mcap", "--set", SHORT],
            {1},
            env={"PYTHONIOENCODING": "ascii"},
        ),
        Case("stdout closed", ["run", "--out", "c.mcap", "--set", SHORT], {74}, close=1),
        Case("stderr closed", ["run", "--out", "c.mcap", "--set", SHORT], {1}, close=2),
        Case("stdin closed", ["run", "--out", "c.mcap", "--set", SHORT], {1}, close=0),
        Case(
            "a scheduler that never answers",
            ["montecarlo", "--runs", "1", "--scheduler", "tcp://127.0.0.1:18799"],
            {2},
            setup=_SilentServer,
            timeout=60,
        ),
        Case(
            "bench onto an existing report",
            ["bench", "--quick", "--out", "."],
            {2},
            {"bench.md": b"my earlier report"},
            keep=["bench.md"],
            timeout=30,
        ),
        Case("bench into a file's folder", ["bench", "--quick", "--out", "keep.txt/sub"], {2}, timeout=30),
        Case(
            "more Monte Carlo workers than cores",
            ["montecarlo", "--runs", "2", "--workers", str(3 * (os.cpu_count() or 1)), "--set", SHORT],
            {0},
            timeout=300,
        ),
    ]


def _cases() -> list[Case]:
    urdf_broken = b"<robot name='x'><link name='a'></robot"
    two_models = (
        b"<?xml version='1.0'?><sdf version='1.9'><model name='a'><link name='l'/></model>"
        b"<model name='b'><link name='l'/></model></sdf>"
    )
    return [
        Case("scenario is a folder", ["run", "--scenario", ".", "--no-log"], {2}),
        Case(
            "scenario is binary",
            ["run", "--scenario", "bin.yaml", "--no-log"],
            {2},
            {"bin.yaml": bytes(range(256))},
        ),
        Case(
            "scenario is a list",
            ["run", "--scenario", "list.yaml", "--no-log"],
            {2},
            {"list.yaml": b"- 1\n- 2\n"},
        ),
        Case(
            "scenario is empty", ["run", "--scenario", "empty.yaml", "--no-log"], {0, 2}, {"empty.yaml": b""}
        ),
        Case(
            "index past the list",
            ["run", "--no-log", "--set", "redundancy_resolution.constraints.99.K=1"],
            {2},
        ),
        Case("model is /dev/null", ["run", "--no-log", "--set", "robot.model=/dev/null"], {2}),
        Case(
            "model is broken XML",
            ["run", "--no-log", "--set", "robot.model=broken.urdf"],
            {2},
            {"broken.urdf": urdf_broken},
        ),
        Case(
            "model holds two robots",
            ["run", "--no-log", "--set", "robot.model=two.sdf"],
            {2},
            {"two.sdf": two_models},
        ),
        Case("unknown task joint", ["run", "--no-log", "--set", "robot.task_joints=[nope]"], {2}),
        Case("unknown tcp frame", ["run", "--no-log", "--set", "robot.tcp_frame=nope"], {2}),
        Case("no characteristic points", ["run", "--no-log", "--set", "robot.characteristic_frames=[]"], {2}),
        Case("seven speeds for six joints", ["run", "--no-log", "--set", "robot.qdot0=[0,0,0,0,0,0,0]"], {2}),
        Case(
            "one mass scale for seven bodies",
            ["run", "--no-log", "--set", "perturbation.mass_scales=[1.0]"],
            {2},
        ),
        Case("duration below one tick", ["run", "--no-log", "--set", "simulation.duration_max=1e-9"], {1}),
        Case(
            "a flower too big to reach",
            ["run", "--no-log", "--set", "path.radius=5", "--set", "simulation.duration_max=6"],
            {1, 3, 4},
        ),
        Case(
            "joint speeds of nothing",
            ["run", "--no-log", "--set", "limits.qdot_max=[1e-300]", "--set", "simulation.duration_max=5"],
            {1, 4, 6},
        ),
        Case(
            "a violent joint controller",
            ["run", "--no-log", "--set", "joint_controller.K_dj=1e12", "--set", SHORT],
            {0, 1, 3, 6},
        ),
        Case(
            "no RRS constraints",
            ["run", "--no-log", "--set", "redundancy_resolution.constraints=[]", "--set", SHORT],
            {1},
        ),
        Case(
            "no PCA constraints",
            ["run", "--no-log", "--set", "path_conditioning.constraints=[]", "--set", SHORT],
            {1},
        ),
        Case(
            "one task joint for a 3-D task",
            ["run", "--no-log", "--set", "robot.task_joints=[joint1]", "--set", SHORT],
            {1, 2, 3, 6},
        ),
        Case(
            "log to a named pipe",
            ["run", "--out", "pipe", "--overwrite", "--set", SHORT],
            {2},
            fifos=["pipe"],
        ),
        Case(
            "html to a named pipe",
            ["run", "--no-log", "--html", "pipe", "--overwrite", "--set", SHORT],
            {2},
            fifos=["pipe"],
        ),
        Case(
            "csv to a named pipe",
            ["plan", "--out", "p.mcap", "--csv", "pipe", "--overwrite", "--set", SHORT],
            {2},
            fifos=["pipe"],
        ),
        Case(
            "log over the scenario",
            ["run", "--scenario", "s.yaml", "--out", "s.yaml", "--overwrite"],
            {2},
            {"s.yaml": b"name: s\n"},
        ),
        Case(
            "plan over the scenario",
            ["plan", "--scenario", "s.yaml", "--out", "s.yaml", "--overwrite"],
            {2},
            {"s.yaml": b"name: s\n"},
        ),
        Case("repair into a folder", ["repair", "keep.txt", "--out", "sub/"], {2}),
        Case("log to a folder name", ["run", "--out", "sub/", "--set", SHORT], {2}),
        Case(
            "html over the scenario",
            ["run", "--scenario", "s.yaml", "--no-log", "--html", "s.yaml", "--overwrite"],
            {2},
            {"s.yaml": b"name: s\n"},
        ),
        Case("figures of a text file", ["figures", "keep.txt", "--out", "figs"], {2}),
        Case(
            "figures of an empty file", ["figures", "empty.mcap", "--out", "figs"], {2}, {"empty.mcap": b""}
        ),
        Case("figures of a folder", ["figures", ".", "--out", "figs"], {2}),
        Case("figures into a file", ["figures", "keep.txt", "--out", "keep.txt"], {2}),
        Case("repair onto itself", ["repair", "keep.txt", "--out", "keep.txt"], {2}),
        Case("repair of nothing", ["repair", "missing.mcap"], {2}),
        Case("model of a missing file", ["model", "--model", "missing.urdf"], {2}),
        Case("plan of a missing scenario", ["plan", "--scenario", "missing.yaml"], {2}),
        Case("run --plan of a text file", ["run", "--plan", "keep.txt", "--no-log"], {2}),
        Case(
            "a panda plan for the puma",
            ["run", "--plan", "keep.txt", "--scenario", "arm4r_flower", "--no-log"],
            {2},
        ),
        Case("montecarlo of no runs", ["montecarlo", "--runs", "0"], {2}),
        Case("an empty override", ["run", "--no-log", "--set", "=5"], {2}),
        Case("an override of a section", ["run", "--no-log", "--set", "limits=5"], {2}),
        Case("a 10 kB override key", ["run", "--no-log", "--set", "x" * 10_000 + "=1"], {2}),
        Case(
            "an integrator asked too much",
            ["run", "--no-log", "--set", "simulation.integrator_accuracy=1e-100"],
            {2},
        ),
        Case(
            "an integrator asked much",
            ["run", "--no-log", "--set", "simulation.integrator_accuracy=1e-10", "--set", SHORT],
            {1},
        ),
        Case("an unknown command", ["paint"], {2}),
        Case("no command", [], {2}),
        Case("layout of a text file", ["layout", "keep.txt", "--out", "k.layout.json"], {2}),
        Case("layout of nothing", ["layout", "missing.mcap"], {2}),
        Case("layout over its log", ["layout", "keep.txt", "--out", "keep.txt", "--overwrite"], {2}),
        Case("layout into a folder", ["layout", "keep.txt", "--out", "sub/"], {2}),
        Case("layout onto a pipe", ["layout", "keep.txt", "--out", "pipe"], {2}, fifos=["pipe"]),
        Case("a layout without a log", ["run", "--no-log", "--layout"], {2}),
        Case("a negative port", ["run", "--no-log", "--foxglove", "--port", "-1"], {2}),
        Case("a port that is a word", ["run", "--no-log", "--foxglove", "--port", "web"], {2}),
        Case("realtime without foxglove", ["plan", "--realtime", "--set", SHORT], {2}),
        *_SecondPass(),
    ]


def _digest(folder: Path) -> dict[str, str]:
    """Every file in ``folder`` (named pipes by their kind: reading one would block)."""
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        if path.is_file()
        else "pipe"
        for path in folder.rglob("*")
        if path.is_file() or path.is_fifo()
    }


def _Readable(log: Path) -> bool:
    """Whether an MCAP file reads whole (its summary, every chunk's CRC); a torn one, say, does not."""
    try:
        with open(log, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for _ in reader.iter_messages():  # every chunk decompressed, its CRC checked
                pass
            return reader.get_summary() is not None
    except Exception:
        return False


def Run(case: Case) -> list[str]:
    """The contract's breaches in one case (none: it held)."""
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        (folder / "keep.txt").write_text("a user's file\n")
        for file, data in case.files.items():
            (folder / file).write_bytes(data)
        for fifo in case.fifos:
            os.mkfifo(folder / fifo)
        if case.setup is not None:
            case.setup(folder)
        before = _digest(folder)
        start = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, "-m", "sm_drake", *case.args],
                cwd=folder,
                capture_output=True,
                text=True,
                timeout=case.timeout,
                env={**os.environ, "PYTHONWARNINGS": "ignore", **case.env},
                preexec_fn=None if case.close is None else functools.partial(os.close, case.close),
            )
        except subprocess.TimeoutExpired:
            return [f"did not end within {case.timeout:g} s"]
        finally:
            while _HELD:
                _HELD.pop().close()
        took = time.monotonic() - start
        problems = []
        err = done.stderr.strip().splitlines()
        if done.returncode not in EXIT_CODES:
            problems.append(f"exit {done.returncode}, not one of the README's")
        elif done.returncode not in case.expect:
            problems.append(f"exit {done.returncode}, expected {sorted(case.expect)}")
        if "Traceback" in done.stderr:
            problems.append("a traceback")
        if done.returncode == 2 and len(err) != 1:
            problems.append(f"{len(err)} lines on stderr for bad input")
        after = _digest(folder)
        overwrite = "--overwrite" in case.args
        changed = [f for f, digest in before.items() if after.get(f) != digest]
        if changed and not overwrite:
            problems.append(f"changed {changed}")
        kept = [f for f in case.keep if after.get(f) != before.get(f)]
        if kept:
            problems.append(f"changed or removed {kept}, which it must keep")
        err = err if case.close != 2 else [""]
        if done.returncode == 2:
            new = sorted(set(after) - set(before))
            if new:
                problems.append(f"bad input, yet wrote {new}")
        for log in sorted(set(after) - set(before)):
            if log.endswith(".mcap") and not _Readable(folder / log):
                problems.append(f"left a log that does not read: {log}")
        print(f"  {done.returncode:3d} {took:5.1f} s  {case.name}: {err[-1] if err else ''}"[:160])
        return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-k", default="", help="only the cases whose name holds this")
    args = parser.parse_args()
    failed = 0
    for case in _cases():
        if args.k not in case.name:
            continue
        problems = Run(case)
        for problem in problems:
            print(f"      BREACH: {problem}")
        failed += bool(problems)
    print(f"hostile pass: {failed} case(s) broke the contract")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
