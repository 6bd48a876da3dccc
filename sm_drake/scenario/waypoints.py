"""A waypoints path's CSV file (``path.file``), read into the scenario's points when it loads, so
that a log or a plan carries the path itself."""

from __future__ import annotations

import csv
from pathlib import Path

from sm_drake.scenario.checker import _SHORT, _finite
from sm_drake.scenario.config import Scenario, ScenarioError, Waypoints
from sm_drake.scenario.parse import _one_line

MAX_WAYPOINTS_FILE_BYTES = 2_000_000  # a CSV of waypoints: 10,000 points (sm_drake.paths.MAX_WAYPOINTS)


def ReadWaypointsFile(file: str | Path, where: str = "path.file") -> tuple[list[list[float]], list[float]]:
    """(points, lambdas) from a CSV of rows ``x,y,z`` (m) or ``lambda,x,y,z``; a first row that is not
    numbers is a header, ``#`` starts a comment. lambdas is empty for three columns.

    Raises:
        ScenarioError: the file is missing, too big, or a row is not 3 or 4 finite numbers.
    """
    path = Path(file)
    try:
        if not path.is_file():  # a folder, a device or a pipe would not end or not be a CSV
            what = "not a file" if path.exists() else "no such file"
            raise ScenarioError(f"{where} = {str(file)!r}: {what}; expected a CSV of points")
        with open(path, "rb") as f:
            data = f.read(MAX_WAYPOINTS_FILE_BYTES + 1)
        if len(data) > MAX_WAYPOINTS_FILE_BYTES:
            raise ScenarioError(f"{where} = {str(file)!r}: over {MAX_WAYPOINTS_FILE_BYTES:,} bytes")
        text = data.decode()
    except (OSError, UnicodeDecodeError, ValueError) as error:
        if isinstance(error, ScenarioError):
            raise
        raise ScenarioError(f"{where} = {str(file)!r}: cannot be read ({_one_line(error)})") from None
    rows = [
        (number, row)
        for number, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and "".join(row).strip() and not row[0].lstrip().startswith("#")
    ]
    if rows and not all(_IsNumber(x) for x in rows[0][1]):
        rows = rows[1:]  # the header
    values = []
    for number, row in rows:
        if len(row) not in (3, 4) or not all(_finite(x) for x in row):
            raise ScenarioError(
                f"{where} = {str(file)!r}, line {number}: {_SHORT.repr(row)}; expected 3 finite numbers "
                "x,y,z (m) or 4, lambda,x,y,z"
            )
        values.append([float(x) for x in row])
    widths = {len(row) for row in values}
    if len(widths) > 1:
        raise ScenarioError(f"{where} = {str(file)!r}: rows of 3 and of 4 numbers; expected one kind")
    if widths == {4}:
        return [row[1:] for row in values], [row[0] for row in values]
    return values, []


def _IsNumber(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _ReadPathFile(scenario: Scenario, folder: Path) -> None:
    """Reads a waypoints file into the path's points (a relative name from ``folder``), so the
    scenario carries the path itself (its log and its plans)."""
    path = scenario.path
    if isinstance(path, Waypoints) and path.file:
        CheckWaypointsSource(path)
        file = Path(path.file)
        path.points, path.lambdas = ReadWaypointsFile(file if file.is_absolute() else folder / file)
        path.file = ""


def CheckWaypointsSource(path: Waypoints, where: str = "path") -> None:
    """Points, or a file of them, not both (and not neither)."""
    if path.points and path.file:
        raise ScenarioError(
            f"{where}: {len(path.points)} points and {where}.file = {path.file!r}; expected one of them"
        )
    if not (path.points or path.file):
        raise ScenarioError(f"{where}.points = []: expected points or {where}.file")
