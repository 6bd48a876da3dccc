"""The live view: a WebSocket client, as the Foxglove app connects, receives every message of a run."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import websockets
from conftest import SM_DRAKE, cli
from mcap.reader import make_reader

pytestmark = pytest.mark.slow  # every test here starts the command or runs for seconds

MESSAGE_DATA, TIME = 1, 2  # the Foxglove WebSocket protocol's binary opcodes: a channel's message, the time
STATIC = {"/scene/static", "/robot_description"}  # once in the file, again every second to the live view


def _FreePort() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _Receive(url: str, deadline: float) -> tuple[dict[int, str], dict, dict]:
    """Connects as soon as the server listens, subscribes to every channel it advertises and keeps
    every message until the server closes the connection: (channel id -> topic, topic -> messages,
    topic -> the server's time when each message came)."""
    while True:
        try:
            connection = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.02)
    topics: dict[int, str] = {}
    received: dict[str, list[tuple[int, bytes]]] = {}
    clocks: dict[str, list[int | None]] = {}
    subscription, now = 0, None
    async with connection:
        try:
            async for message in connection:
                if isinstance(message, str):
                    text = json.loads(message)
                    if text["op"] == "advertise":
                        subscriptions = []
                        for channel in text["channels"]:
                            subscription += 1
                            topics[subscription] = channel["topic"]
                            subscriptions.append({"id": subscription, "channelId": channel["id"]})
                        await connection.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                elif message[0] == MESSAGE_DATA:
                    subscription_id, log_time = struct.unpack_from("<IQ", message, 1)
                    topic = topics[subscription_id]
                    received.setdefault(topic, []).append((log_time, bytes(message[13:])))
                    clocks.setdefault(topic, []).append(now)
                elif message[0] == TIME:
                    (now,) = struct.unpack_from("<Q", message, 1)
        except websockets.ConnectionClosed:
            pass
    return topics, received, clocks


def Serve(command: list[str], port: int, host: str = "127.0.0.1") -> tuple[dict, dict, dict, int, str]:
    """Runs the command (with ``--foxglove --port port``) while a client connected to ``host`` receives:
    (channel id -> topic, topic -> messages received, topic -> the server's time at each, exit code,
    stderr)."""
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as process:
        try:
            topics, received, clocks = asyncio.run(_Receive(f"ws://{host}:{port}", time.monotonic() + 60))
            _, stderr = process.communicate(timeout=120)
        finally:
            process.kill()
    return topics, received, clocks, process.returncode, stderr


def Logged(log) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> (log time, bytes) of every message of an MCAP file, in its order."""
    logged: dict[str, list[tuple[int, bytes]]] = {}
    with open(log, "rb") as f:
        for _, channel, message in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False):
            logged.setdefault(channel.topic, []).append((message.log_time, message.data))
    return logged


def AssertStreamed(logged: list, got: list, topic: str, within: float) -> None:
    """From the subscription on, every message, in order, byte for byte (a contiguous suffix of the
    log's), the first within ``within`` s of simulated time."""
    assert got == logged[len(logged) - len(got) :], topic
    assert got and got[0][0] <= within * 1e9, f"{topic}: the client subscribed late"


@pytest.mark.parametrize(
    ("command", "code"),
    [(["run"], 1), (["plan"], 5)],  # 1 s is not the whole task: "not completed", a plan that fails its check
    ids=["run", "plan"],
)
def test_a_connected_client_receives_every_message_of_the_run_as_the_log_has_it(tmp_path, command, code):
    port, log = _FreePort(), tmp_path / "live.mcap"
    command = [*SM_DRAKE, *command, "--foxglove", "--port", str(port), "--realtime"]
    command += ["--out", str(log), "--set", "simulation.duration_max=1.2"]  # the static topics again at 1 s
    topics, received, clocks, returncode, stderr = Serve(command, port)
    assert returncode == code, stderr
    assert f"foxglove: ws://127.0.0.1:{port}" in stderr
    logged = Logged(log)
    # A plan's /plan is written after its run, when the file is made: not a live channel.
    live = set(logged) - {"/plan"}
    assert live <= set(topics.values()) and live == set(received) - {"/plan"}
    for topic in live - STATIC:
        AssertStreamed(logged[topic], received[topic], topic, within=0.1)
        # Each message comes about when the server's time says its tick: the app stamps it so. The
        # SDK sends the time ahead of the data; 10 ms batches keep them close (200 ticks: 22 ms).
        # (nan: a message before the server's first time)
        late = np.array(clocks[topic], dtype=float) - [log_time for log_time, _ in received[topic]]
        assert np.nanmedian(np.abs(late)) <= 10e6, f"{topic}: stamped {np.nanmedian(late) / 1e6} ms late"
    for topic in STATIC:  # the file's one message, every second: a client joining late draws the robot
        ((_, data),) = logged[topic]
        assert {d for _, d in received[topic]} == {data}, topic
        assert {t for t, _ in received[topic]} <= {0, 1_000_000_000}, topic
    assert len(received["/redundancy_resolution"]) >= 2200  # of 2401 ticks


def test_a_port_in_use_is_refused_in_one_line_before_any_log_is_written(tmp_path):
    import foxglove

    server = foxglove.start_server(port=0)
    try:
        log = tmp_path / "never.mcap"
        result = cli("run", "--foxglove", "--port", str(server.port), "--out", str(log))
    finally:
        server.stop()
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith("sm-drake: error: cannot serve the live view on")
    assert not log.exists()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--realtime"], "--port and --realtime set the live view: give them with --foxglove"),
        (["--host", "0.0.0.0"], "--host, --port and --realtime set the live view: give them with --foxglove"),
        (["--foxglove", "--port", "70000"], "70000 is not a port number"),
        (
            ["--foxglove", "--host", "bad host"],
            "argument --host: 'bad host' is not an address or a host name",
        ),
        (["--foxglove", "--host", "1.2.3"], "'1.2.3' is not an address or a host name"),
        (["--foxglove", "--host", "nosuchhost.invalid"], "--host nosuchhost.invalid: no such host"),
        # TEST-NET-3 (RFC 5737): an address of no machine's own.
        (["--foxglove", "--host", "203.0.113.1"], "--host 203.0.113.1: not an address of this machine"),
    ],
)
def test_live_view_options_out_of_place(arguments, message):
    result = cli("run", "--no-log", *arguments)
    assert result.returncode == 2 and message in result.stderr
    assert result.stderr.startswith("sm-drake: error: ") and result.stderr.count("\n") == 1, result.stderr


def _NonLoopbackAddress() -> str | None:
    """This machine's IPv4 address on its default route (a UDP socket's, connected: no packet is sent)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
        except OSError:
            return None
        address = s.getsockname()[0]
    return None if address.startswith("127.") else address


def test_host_0_0_0_0_serves_other_machines_and_the_default_this_one_only(tmp_path):
    """--host 0.0.0.0: a client reaching this machine by its network address receives the run; by
    default (127.0.0.1) that address is refused while loopback connects."""
    address = _NonLoopbackAddress()
    if address is None:
        pytest.skip("this machine has no network address besides loopback")
    short = ["--no-log", "--realtime", "--set", "simulation.duration_max=0.5"]
    port = _FreePort()
    command = [
        *SM_DRAKE,
        "run",
        "--foxglove",
        "--host",
        "0.0.0.0",
        "--port",
        str(port),
    ]
    _, received, _, returncode, stderr = Serve([*command, *short], port, host=address)
    assert returncode == 1, stderr  # 0.5 s is not the whole task
    assert f"foxglove: ws://0.0.0.0:{port}" in stderr
    assert len(received["/redundancy_resolution"]) >= 800  # of 1001 ticks

    async def Reachable(port: int) -> tuple[bool, bool]:
        deadline = time.monotonic() + 60
        while True:  # loopback first: the server listens
            try:
                loopback = await websockets.connect(
                    f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]
                )
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.02)
        async with loopback:
            try:
                async with websockets.connect(f"ws://{address}:{port}", subprotocols=["foxglove.sdk.v1"]):
                    return True, True
            except OSError:
                return True, False

    port = _FreePort()
    command = [*SM_DRAKE, "run", "--foxglove", "--port", str(port), *short]
    with subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as process:
        try:
            assert asyncio.run(Reachable(port)) == (True, False)
            process.communicate(timeout=120)
        finally:
            process.kill()


def test_ctrl_c_closes_the_server_and_the_log(tmp_path):
    import signal

    port, log = _FreePort(), tmp_path / "stopped.mcap"
    command = [*SM_DRAKE, "run", "--foxglove", "--port", str(port), "--realtime"]
    with subprocess.Popen(
        [*command, "--out", str(log)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True
    ) as process:
        try:
            for line in process.stderr:  # the server listens, then the run's progress comes at 0.1 s
                if line.strip().startswith("t ="):
                    break
            process.send_signal(signal.SIGINT)
            stderr = process.stderr.read()
            process.wait(timeout=60)
        finally:
            process.kill()
    assert process.returncode == 130, stderr
    assert "interrupted; the log was closed and is valid up to here" in stderr
    with open(log, "rb") as f:
        assert make_reader(f, validate_crcs=True).get_summary().statistics.message_count > 0
    with socket.socket() as s:  # the port is free again
        s.bind(("127.0.0.1", port))


def test_an_app_of_the_older_subprotocol_watches_through_the_bridge_in_tools(tmp_path):
    """foxglove-sdk refuses foxglove.websocket.v1 (Studio 1.48's); tools/foxglove_ws_v1.py renames it
    in the upgrade and copies the rest: a client of that subprotocol gets the run's messages."""
    port, bridge_port = _FreePort(), _FreePort()
    tool = Path(__file__).resolve().parents[1] / "tools" / "foxglove_ws_v1.py"
    bridge = subprocess.Popen(
        [sys.executable, str(tool), str(bridge_port), str(port)], stdout=subprocess.PIPE, text=True
    )
    assert bridge.stdout.readline().strip() == "bridging"
    command = [*SM_DRAKE, "run", "--foxglove", "--port", str(port), "--realtime"]
    command += ["--no-log", "--set", "simulation.duration_max=0.5"]

    async def direct_and_bridged():
        deadline = time.monotonic() + 60
        while True:  # the server itself refuses the older name
            try:
                async with websockets.connect(
                    f"ws://127.0.0.1:{port}", subprotocols=["foxglove.websocket.v1"]
                ):
                    pytest.fail("foxglove-sdk accepted foxglove.websocket.v1: the bridge is no longer needed")
            except websockets.InvalidStatus as refused:
                assert refused.response.status_code == 400
                break
            except OSError:
                assert time.monotonic() < deadline, "the live view never listened"
                await asyncio.sleep(0.02)
        async with websockets.connect(
            f"ws://127.0.0.1:{bridge_port}", subprotocols=["foxglove.websocket.v1"], max_size=None
        ) as connection:
            assert connection.subprotocol == "foxglove.websocket.v1"
            topics, got = {}, {}
            async for message in connection:
                if isinstance(message, str):
                    text = json.loads(message)
                    if text["op"] == "advertise":
                        topics = {c["id"]: c["topic"] for c in text["channels"]}
                        subscribe = [{"id": i, "channelId": i} for i in topics]
                        await connection.send(json.dumps({"op": "subscribe", "subscriptions": subscribe}))
                elif message[0] == MESSAGE_DATA:
                    (subscription,) = struct.unpack_from("<I", message, 1)
                    got[topics[subscription]] = got.get(topics[subscription], 0) + 1
            return got

    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as process:
        try:
            got = asyncio.run(direct_and_bridged())
            _, stderr = process.communicate(timeout=120)
        finally:
            process.kill()
            bridge.terminate()
            bridge.communicate(timeout=30)
    assert process.returncode == 1, stderr  # 0.5 s is not the whole task
    assert got.get("/redundancy_resolution", 0) >= 800 and got.get("/tf", 0) >= 40  # of 1001 ticks, 51


async def _StalledClient(url: str, deadline: float):
    """A client that subscribes to every channel and then reads no more (its queue of one full, it
    stops reading the socket): the connection, open."""
    while True:
        try:
            connection = await websockets.connect(
                url, subprotocols=["foxglove.sdk.v1"], max_size=None, max_queue=1
            )
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.02)
    async for message in connection:
        if isinstance(message, str) and json.loads(message)["op"] == "advertise":
            channels = json.loads(message)["channels"]
            subscriptions = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(channels)]
            await connection.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            return connection


@pytest.mark.slow
def test_a_client_that_stops_reading_does_not_hold_the_command(tmp_path):
    """The server's stop waits for no client: the command ends when its run does (here, a bound of
    30 s against the SDK's 45 s or so for such a client)."""
    port = _FreePort()
    command = [*SM_DRAKE, "run", "--no-log", "--foxglove", "--port", str(port)]
    command += ["--set", "simulation.duration_max=2"]  # more than the socket buffers hold
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as process:
        try:

            async def ended():
                while process.poll() is None:
                    await asyncio.sleep(0.1)

            async def stall():
                connection = await _StalledClient(f"ws://127.0.0.1:{port}", time.monotonic() + 60)
                try:
                    await asyncio.wait_for(ended(), timeout=30)  # the run itself takes a few seconds
                finally:
                    connection.transport.abort()

            asyncio.run(stall())
            _, stderr = process.communicate(timeout=10)
        finally:
            process.kill()
    assert process.returncode == 1 and "Traceback" not in stderr, stderr
