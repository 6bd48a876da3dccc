"""The live view's options (``--foxglove``, ``--host``, ``--port``, ``--realtime``): added to a
command's parser (:func:`AddLiveOptions`), and checked into the
:class:`~sm_drake.log.live.LiveView` they ask for (:func:`LiveViewOf`)."""

from __future__ import annotations

import argparse
import ipaddress
import re
import socket
import sys

from sm_drake.log.live import LiveView
from sm_drake.scenario import ScenarioError


def AddLiveOptions(parser) -> None:
    """The live view's options, of ``run`` and ``plan``."""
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


def _Port(text: str) -> int:
    """--port: a TCP port, 0 (any free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0 to 65535)") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (0 to 65535)")
    return port


def LiveViewOf(args) -> LiveView | None:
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
