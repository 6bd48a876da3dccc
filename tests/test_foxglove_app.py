"""Foxglove Studio 1.48, the open-source app, in headless Chromium (tools/foxglove_app/studio.mjs): a
short run's log opened with its layout as a user does, and a live run joined.

The 3D panel draws the robot when its picture differs, over enough of the panel, from the same view of
the same log with the robot's entities (/scene/static, ids ``robot/...``) taken out: the frame axes, paths and
planes are in both pictures, so only the robot counts. A plot has data when its canvas has pixels of
colour: Studio draws the axes, grid, labels and time cursor in greys, the series in its palette."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[1]
STUDIO = ROOT / "tools" / "foxglove_app"
CHROMIUM = shutil.which("chromium")
NODE = shutil.which("node")
INSTALLED = all(
    (STUDIO / "node_modules" / package / "package.json").is_file()
    for package in ("@foxglove/studio-base", "puppeteer-core", "react", "react-dom")
)
# .ci/run installs Debian's chromium and sets this (make test installs the app with npm), so CI cannot
# skip these tests.
REQUIRED = os.environ.get("SM_DRAKE_REQUIRE_CHROMIUM") == "1"
MISSING = ", ".join(
    name
    for name, found in [
        ("Debian's chromium", CHROMIUM),
        ("Node.js", NODE),
        ("tools/foxglove_app's npm ci", INSTALLED),
    ]
    if not found
)
pytestmark = pytest.mark.slow  # runs the command and the app in a browser

if MISSING and not REQUIRED:
    pytest.skip(f"no {MISSING}", allow_module_level=True)

DURATION_S = 1.0  # simulated; the log's end is this
SEEK = 0.5  # the timeline clicked at half of it
ROBOT_PREFIX = "robot/"  # foxglove_entities.RobotEntities: one entity per body
# The robot drawn: it changes at least this share of the 3D panel's canvas (the PUMA-560 changes 10 %
# of it at the layout's camera; with no robot drawn, nothing changes).
ROBOT_SHARE = 0.01
CHANGED = 0.1  # a pixel changed: one channel by more than this (of 1)
# A plot has data: this many pixels of colour (channels apart by CHROMA or more) in its canvas.
CHROMA = 64 / 255
SERIES_PIXELS = 20
TIMEOUT_S = 90  # each wait of the driver; a whole session is given 4 times this
WIDTH, HEIGHT = 1440, 900  # the page


class RobotNotDrawnError(AssertionError):
    """The 3D panel does not draw the robot."""


class NotJoinedError(AssertionError):
    """The app could not join the live run."""


class _Studio:
    """``node studio.mjs ARGS``: its JSON events, and an end that leaves no process behind (the driver,
    and the browser it started, by its id)."""

    def __init__(self, args: list, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self._stderr = open(folder / "studio.stderr", "w")  # noqa: SIM115 (closed by Close)
        self._log = open(folder / "events.jsonl", "w")  # noqa: SIM115 (closed by Close)
        command = [NODE or "node", str(STUDIO / "studio.mjs"), "--width", WIDTH, "--height", HEIGHT, *args]
        self.process = subprocess.Popen(
            [*map(str, command), "--out", str(folder)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
            start_new_session=True,
        )
        self.browser: int | None = None
        self.events: list[dict] = []
        self._queue: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._Read, daemon=True)
        self._reader.start()

    def _Read(self):
        for line in self.process.stdout:
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if event.get("event") == "browser":
                self.browser = event.get("pid")
            self._log.write(line)
            self.events.append(event)
            self._queue.put(event)
        self._queue.put(None)

    def Next(self, kind: str, timeout: float) -> dict:
        """The next event of ``kind``, within ``timeout`` s; fails on the driver's error or end."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                event = self._queue.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"Studio: no {kind!r} in {timeout:.0f} s; see {self.folder}") from None
            if event is None or event.get("event") == "error":
                message = (event or {}).get("message") or (self.folder / "studio.stderr").read_text()[-2000:]
                raise AssertionError(f"Studio: {message}; see {self.folder}")
            if event.get("event") == kind:
                return event

    def Views(self, timeout: float) -> dict[str, dict]:
        """Every view (by name) and the closing event (``done``), once the driver is done."""
        done = self.Next("done", timeout)
        return {e["name"]: e for e in self.events if e.get("event") == "view"} | {"done": done}

    def Send(self, line: str) -> None:
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def Close(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)  # the driver closes its browser on the way out
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        if self.browser and _Alive(self.browser, "chrom"):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.browser, signal.SIGKILL)
        self._reader.join(timeout=5)
        for stream in (self.process.stdin, self.process.stdout, self._stderr, self._log):
            stream.close()


def _Alive(pid: int, name: str) -> bool:
    """Whether process ``pid`` still runs, as a program with ``name`` in its path."""
    try:
        return name in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode()
    except (OSError, IndexError):
        return False


def _FreePort() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _SmDrake(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sm_drake", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def WithoutRobot(log: Path, out: Path) -> list[str]:
    """Writes ``log`` again with the robot's entities (ids ``robot/...``) taken out of every scene
    update (/scene/static's and /scene's messages); returns their ids."""
    removed: set[str] = set()
    with open(log, "rb") as source, open(out, "wb") as target:
        reader = make_reader(source)
        decoders = DecoderFactory()
        summary = reader.get_summary()
        writer = Writer(target)
        writer.start(profile=reader.get_header().profile, library="sm-drake tests")
        schemas = {i: writer.register_schema(s.name, s.encoding, s.data) for i, s in summary.schemas.items()}
        channels = {
            i: writer.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata)
            for i, c in summary.channels.items()
        }
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            data = message.data
            if schema is not None and schema.name == "foxglove.SceneUpdate":
                decoded = decoders.decoder_for(channel.message_encoding, schema)(data)
                robot = [e for e in decoded.entities if e.id.startswith(ROBOT_PREFIX)]
                if robot:
                    removed.update(e.id for e in robot)
                    kept = [e for e in decoded.entities if not e.id.startswith(ROBOT_PREFIX)]
                    del decoded.entities[:]
                    decoded.entities.extend(kept)
                    data = decoded.SerializeToString()
            writer.add_message(
                channels[channel.id], message.log_time, data, message.publish_time, message.sequence
            )
        writer.finish()
    return sorted(removed)


def _Image(png) -> np.ndarray:
    return matplotlib.image.imread(png)[..., :3]


def _Crop(image: np.ndarray, box: dict) -> np.ndarray:
    x, y, w, h = (round(box[k]) for k in ("x", "y", "width", "height"))
    return image[y : y + h, x : x + w]


def _Panel(view: dict, prefix: str) -> dict:
    (panel,) = [p for p in view["panels"] if p["id"].startswith(prefix)]
    return panel


def RobotShare(view: dict, reference: dict) -> float:
    """The share of the 3D panel's canvas that differs between ``view`` and ``reference``, the same
    view of the log without the robot."""
    box = _Panel(view, "3D!")["canvas"]
    assert box == _Panel(reference, "3D!")["canvas"], "the two pages lay the panels out differently"
    assert view["time"] == reference["time"], (
        f"{view['png']} at {view['time']}, {reference['png']} at {reference['time']}"
    )
    a, b = _Crop(_Image(view["png"]), box), _Crop(_Image(reference["png"]), box)
    return float((np.abs(a - b).max(axis=2) > CHANGED).mean())


def SeriesPixels(png, box: dict) -> int:
    """Pixels of colour in a plot's canvas."""
    canvas = _Crop(_Image(png), box)
    return int(((canvas.max(axis=2) - canvas.min(axis=2)) >= CHROMA).sum())


@pytest.fixture(scope="module")
def app():
    """The driver; a failure if something it needs is missing (the module is skipped, above, unless
    required)."""
    if MISSING:
        pytest.fail(f"SM_DRAKE_REQUIRE_CHROMIUM=1 but no {MISSING}")  # skipped above when not required
    return STUDIO


@pytest.fixture(scope="module")
def run(app, tmp_path_factory):
    """A short run's log, its layout, and the log again without the robot."""
    folder = tmp_path_factory.mktemp("foxglove_app")
    log, layout, bare = folder / "run.mcap", folder / "run.layout.json", folder / "run.no_robot.mcap"
    result = _SmDrake("run", "--set", f"simulation.duration_max={DURATION_S}", "--out", log)
    assert result.returncode == 1, result.stderr  # a second does not finish the task
    result = _SmDrake("layout", log, "--out", layout)
    assert result.returncode == 0, result.stderr
    removed = WithoutRobot(log, bare)
    assert removed, f"the log has no scene entity {ROBOT_PREFIX}...: {log}"
    return {"folder": folder, "log": log, "layout": layout, "bare": bare}


@pytest.fixture(scope="module")
def opened(run):
    """The log, and the log without the robot, opened in the app (side by side, each in its own
    browser) with the layout, at open and after a click on the timeline: their views by name."""
    common = ["--layout", run["layout"], "--layout-after-load", "--seek", SEEK, "--timeout", TIMEOUT_S]
    with_robot = _Studio([*common, "--log", run["log"]], run["folder"] / "app")
    without = _Studio([*common, "--log", run["bare"], "--no-plots"], run["folder"] / "app_no_robot")
    try:
        return with_robot.Views(4 * TIMEOUT_S), without.Views(4 * TIMEOUT_S)
    finally:
        with_robot.Close()
        without.Close()


def test_the_app_opens_the_log_in_its_layout(run, opened):
    views, _ = opened
    layout = json.loads(run["layout"].read_text())
    for name in ("open", "seek1"):
        view = views[name]
        assert view["settled"], f"the 3D panel never settled: {view['png']}"
        assert {p["id"] for p in view["panels"]} == set(layout["configById"]), view["png"]
        assert not view["errors"], view["errors"]
    assert views["open"]["time"] != views["seek1"]["time"], "the click on the timeline did not seek"
    assert not views["done"]["page_errors"], views["done"]["page_errors"]


@pytest.mark.parametrize("name", ["open", "seek1"])
def test_every_plot_has_data(opened, name):
    view = opened[0][name]
    plots = [p for p in view["panels"] if p["id"].startswith("Plot!")]
    assert plots
    for plot in plots:
        for color in plot["colors"]:  # the legend's boxes: the criterion holds for Studio's palette
            rgb = [int(c) for c in color.strip("rgba()").split(",")[:3]]
            assert max(rgb) - min(rgb) >= 255 * CHROMA, f"{plot['title']}: a series in grey ({color})"
        best = view["plots"][plot["id"]]
        assert best["png"], f"{plot['title']}: no screenshot of it; see {view['png']}"
        pixels = SeriesPixels(best["png"], plot["canvas"])
        assert pixels >= SERIES_PIXELS, (
            f"{plot['title']} shows no data: {pixels} pixels of colour in {best['png']}"
        )


def AssertRobot(view: dict, reference: dict, when: str) -> None:
    share = RobotShare(view, reference)
    if share < ROBOT_SHARE:
        raise RobotNotDrawnError(
            f"no robot {when} ({view['time']} s): {share:.2%} of the 3D panel changed, "
            f"{ROBOT_SHARE:.0%} wanted; {view['png']}, {reference['png']}"
        )


def test_the_3d_panel_draws_the_robot_at_open(opened):
    views, bare = opened
    AssertRobot(views["open"], bare["open"], "at open")


def test_the_3d_panel_draws_the_robot_after_a_seek(opened):
    views, bare = opened
    AssertRobot(views["seek1"], bare["seek1"], "after a click on the timeline")


LIVE_S = 8.0  # simulated, paced to the wall clock: the app takes 2 s or so to join, 4 on a busy machine
JOIN_AFTER_S = 1.0  # the app joins this long after the run's server listens
STUDIO_SUBPROTOCOL = "foxglove.websocket.v1"  # the only one Studio 1.48 speaks


def _Lines(stream, into: queue.Queue) -> threading.Thread:
    def read():
        for line in stream:
            into.put(line)
        into.put(None)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


@pytest.fixture(scope="module")
def live(run):
    """A live run (``sm-drake run --foxglove --realtime``) the app joins a second after its server
    listens, and what the app shows once the run is over."""
    folder, port, bridge_port = run["folder"] / "live", _FreePort(), _FreePort()
    log = folder / "live.mcap"
    # Studio 1.48 asks for foxglove.websocket.v1, which foxglove-sdk's server refuses: it joins through
    # the bridge in tools/ (docs/log.md, Live view).
    bridge = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "foxglove_ws_v1.py"), str(bridge_port), str(port)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert bridge.stdout.readline().strip() == "bridging"
    studio = _Studio(
        ["--layout", run["layout"], "--live", f"ws://127.0.0.1:{bridge_port}", "--timeout", TIMEOUT_S], folder
    )
    command = [sys.executable, "-m", "sm_drake", "run", "--foxglove", "--port", str(port), "--realtime"]
    command += ["--set", f"simulation.duration_max={LIVE_S}", "--out", str(log)]
    process, stderr, lines = None, [], queue.Queue()
    try:
        studio.Next("ready", TIMEOUT_S)  # the app's bundle loaded: it joins when told
        process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        reader = _Lines(process.stderr, lines)
        deadline = time.monotonic() + TIMEOUT_S
        while not any(line.startswith("foxglove: ws://") for line in stderr):
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            assert line is not None, f"the live run ended before it served: {''.join(stderr)}"
            stderr.append(line)
        time.sleep(JOIN_AFTER_S)
        studio.Send("join")
        returncode = process.wait(timeout=4 * TIMEOUT_S)
        while (line := lines.get(timeout=10)) is not None:
            stderr.append(line)
        reader.join(timeout=10)
        studio.Send("end")
        views = studio.Views(4 * TIMEOUT_S)
    finally:
        studio.Close()
        bridge.terminate()
        bridge.communicate(timeout=30)
        if process is not None:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            process.stderr.close()
        (folder / "run.stderr").write_text("".join(stderr))
    return {
        "port": port,
        "bridge_port": bridge_port,
        "log": log,
        "layout": run["layout"],
        "returncode": returncode,
        "stderr": "".join(stderr),
        **views,
    }


def test_the_app_tries_to_join_a_live_run(live):
    assert live["returncode"] == 1, live["stderr"]  # 8 s do not finish the task
    assert f"foxglove: ws://127.0.0.1:{live['port']}" in live["stderr"]
    url = f"ws://127.0.0.1:{live['bridge_port']}"  # the bridge's
    tried = [s for s in live["done"]["websockets"] if s["url"].rstrip("/") == url]
    assert tried, f"the app never connected to {url}: {live['done']['websockets']}"
    assert {s["asked"] for s in tried} <= {STUDIO_SUBPROTOCOL, None}, tried  # None: the server had gone
    assert not live["done"]["page_errors"], live["done"]["page_errors"]
    assert live["log"].stat().st_size > 0


def test_the_live_view_draws_the_robot(live, opened, tmp_path):
    """At the run's end the live view stays: on the robot's pixels in the log's own picture at its
    end (where it differs from the log's picture without the robot), the live view matches the
    picture with the robot."""
    joined = [
        s for s in live["done"]["websockets"] if s["protocol"] == STUDIO_SUBPROTOCOL and s["frames_received"]
    ]
    if not joined:
        answers = sorted({s["error"] or f"HTTP {s['status']}" for s in live["done"]["websockets"]})
        raise NotJoinedError(f"Studio 1.48 asked for {STUDIO_SUBPROTOCOL}; the server answered: {answers}")
    view = live["live"]
    with open(live["log"], "rb") as f:
        end_ns = make_reader(f).get_summary().statistics.message_end_time
    bare = tmp_path / "live.no_robot.mcap"
    assert WithoutRobot(live["log"], bare)
    # The log's pages have a timeline below the panels, the live page may not: a taller page gives
    # the log's 3D panel the live one's size.
    taller = _Panel(view, "3D!")["canvas"]["height"] - _Panel(opened[0]["open"], "3D!")["canvas"]["height"]
    common = ["--layout", live["layout"], "--layout-after-load", "--no-plots", "--timeout", TIMEOUT_S]
    common += ["--time", f"{end_ns / 1e9:.9f}", "--height", round(HEIGHT + taller)]
    with_robot = _Studio([*common, "--log", live["log"]], tmp_path / "end")
    without = _Studio([*common, "--log", bare], tmp_path / "end_no_robot")
    try:
        end, end_bare = with_robot.Views(4 * TIMEOUT_S)["open"], without.Views(4 * TIMEOUT_S)["open"]
    finally:
        with_robot.Close()
        without.Close()
    assert RobotShare(end, end_bare) >= ROBOT_SHARE, f"the log has no robot at its end: {end['png']}"
    box = _Panel(end, "3D!")["canvas"]
    assert _Panel(view, "3D!")["canvas"] == box, (
        f"the live page lays the panels out differently: {view['png']}"
    )
    robot, without_robot, seen = (_Crop(_Image(v["png"]), box) for v in (end, end_bare, view))
    footprint = np.abs(robot - without_robot).max(axis=2) > CHANGED
    matches = (np.abs(seen - robot).max(axis=2) <= CHANGED)[footprint].mean()
    assert matches >= 0.5, f"the live view shows {matches:.0%} of the robot: {view['png']}, {end['png']}"
