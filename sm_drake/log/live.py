"""The live view: a run's log channels streamed to the Foxglove app while it runs.

foxglove-sdk's WebSocket server is one more sink of the log's private
``foxglove.Context``, beside the MCAP file: the Foxglove app connected to
``ws://HOST:PORT`` (*Open connection* → *Foxglove WebSocket*) receives every
channel of the log (the blocks' signals, /tf, /scene) as the run writes it,
each tick's messages just after the server's time message of that tick (the
app stamps a live message with the server's latest time; written 20 ticks at
a time, so that the stamp is within about 10 ms of the tick), and the static
topics (/scene/static, /robot_description) every second, so a client joining
late draws the robot within a second. The server's backlog per client holds
several of the file's batches of 200 ticks: a connected client misses no
message (the SDK's default of 1024 drops most of a batch).
``realtime`` paces the run to simulated time, so the view moves as the robot
would; otherwise the run goes as fast as it computes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import foxglove
from foxglove.websocket import Capability

from sm_drake.errors import SmDrakeError
from sm_drake.log.mcap_log import BATCH_TICKS

# /tf and /scene write at most one message a tick each, beside the signal channels.
SCENE_CHANNELS = 2
BACKLOG_BATCHES = 4  # batches a client may fall behind by before the server drops messages
# Ticks written at once to a live view: the app stamps a live message with the server's latest time,
# which the SDK sends ahead of the data; a 10 ms batch (the /tf rate) keeps a message within about 10 ms
# of its tick (measured: median 3 ms, at most 9; 200 ticks: median 22 ms, up to 80).
LIVE_BATCH_TICKS = 20
LINGER_S = 0.3  # the server's time to send its last messages once the run ends
STOP_S = 2.0  # the most the server's stop may take once the run ends (a client that stopped reading)


class LiveViewError(SmDrakeError, RuntimeError):
    """The live view's server could not start (a port in use, say)."""


@dataclass
class LiveView:
    """Where and how to stream a run: foxglove-sdk's WebSocket server on ``host:port``."""

    port: int = 8765  # 0: any free port
    host: str = "127.0.0.1"
    realtime: bool = False  # pace the run to simulated time
    announce: Callable[[str], None] | None = None  # told the server's URL once it listens


class LiveServer:
    """The running server of a :class:`LiveView` (a context manager: stopped on exit, whatever ends
    the run).

    Args:
        view: where and how.
        context: the log's foxglove context (``TrackingLog.context``).
        channels: how many signal channels the log has (sizes the backlog).
        leave_out: ids of the context's channels not to serve (those the file alone records).

    Raises:
        LiveViewError: the server could not start; one line naming the address.
    """

    def __init__(
        self, view: LiveView, context: foxglove.Context, channels: int, leave_out: set[int] = frozenset()
    ):
        self.view = view
        backlog = BACKLOG_BATCHES * BATCH_TICKS * (channels + SCENE_CHANNELS)
        try:
            self.server = foxglove.start_server(
                name="sm-drake",
                host=view.host,
                port=view.port,
                context=context,
                capabilities=[Capability.Time],
                message_backlog_size=backlog,
                channel_filter=lambda channel: channel.id not in leave_out,
            )
        except Exception as error:  # the SDK raises its own kinds: one line for the user
            raise LiveViewError(
                f"cannot serve the live view on {view.host}:{view.port} ({error}); "
                "choose another port with --port"
            ) from None
        self._start = time.perf_counter()

    @property
    def url(self) -> str:
        return f"ws://{self.view.host}:{self.server.port}"

    def Tick(self, t: float) -> None:
        """With ``realtime``, waits until the simulated time ``t`` s is due (the log's sink tells the
        clients each tick's time, :func:`ServeLive`)."""
        if self.view.realtime:
            ahead = self._start + t - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> bool:
        # The last batch is in the server's queues as the run ends: stopping at once dropped the
        # last messages of a busy machine's replay (a client missed 8 of them); a moment lets them go.
        time.sleep(LINGER_S)
        # A client that subscribed and stopped reading holds the SDK's stop (measured: about 45 s);
        # the stop is left to finish on a thread of its own after STOP_S, the command ending meanwhile.
        stopping = threading.Thread(target=self.server.stop, name="sm-drake-live-stop", daemon=True)
        stopping.start()
        stopping.join(STOP_S)
        return False


def ServeLive(stack, view: LiveView, context: foxglove.Context, sink, *, file: bool) -> LiveServer:
    """Starts the live view of a run's log on ``stack`` (a ``contextlib.ExitStack``: stopped with it).

    ``sink``: the run's :class:`~sm_drake.log.mcap_log.McapLogger`. Without a
    ``file`` to flush it, its last rows go to the server however the run ends.
    Start it before the file is opened: a port in use then touches no log.
    """
    server = stack.enter_context(LiveServer(view, context, len(sink.layouts), sink.file_only))
    sink.on_time = server.server.broadcast_time  # each tick's time, just before its messages
    sink.Batch(LIVE_BATCH_TICKS)
    stack.callback(setattr, sink, "on_time", None)
    if not file:
        stack.callback(sink.WritePending, everything=True)
    if view.announce is not None:
        view.announce(server.url)
    return server
