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
import hashlib
import os
import subprocess
import sys
import tempfile
import time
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
        before = _digest(folder)
        start = time.monotonic()
        try:
            done = subprocess.run(
                [sys.executable, "-m", "sm_drake", *case.args],
                cwd=folder,
                capture_output=True,
                text=True,
                timeout=case.timeout,
                env={**os.environ, "PYTHONWARNINGS": "ignore"},
            )
        except subprocess.TimeoutExpired:
            return [f"did not end within {case.timeout:g} s"]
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
