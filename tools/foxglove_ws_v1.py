"""Lets an app that speaks only the ``foxglove.websocket.v1`` subprotocol watch a live run.

foxglove-sdk's server accepts only ``foxglove.sdk.v1`` (every version on PyPI,
measured: docs/log.md, *Live view*); Foxglove Studio 1.48 and Lichtblick
before 1.22.1 ask for ``foxglove.websocket.v1`` and get HTTP 400. The two
protocols are the same but for that name. This bridge listens on its own
port, renames the subprotocol in the HTTP upgrade (the request's to the
server's name, the answer's back), and then copies the bytes both ways as
they are::

    sm-drake run --foxglove --port 8765 --realtime &
    python tools/foxglove_ws_v1.py 8766 8765   # then connect the app to ws://127.0.0.1:8766

The real-app test (tests/test_foxglove_app.py) joins Studio 1.48 to a live
run through it.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib

APP, SERVER = b"foxglove.websocket.v1", b"foxglove.sdk.v1"
HEAD_LIMIT = 64 * 1024  # an HTTP upgrade's head, at most


def Rename(head: bytes, old: bytes, new: bytes) -> bytes:
    """The HTTP head with ``old`` replaced by ``new`` in its Sec-WebSocket-Protocol header alone."""
    lines = head.split(b"\r\n")
    for i, line in enumerate(lines):
        name, colon, value = line.partition(b":")
        if colon and name.strip().lower() == b"sec-websocket-protocol":
            lines[i] = name + colon + value.replace(old, new)
    return b"\r\n".join(lines)


async def _Copy(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while data := await reader.read(1 << 16):
            writer.write(data)
            await writer.drain()
    except ConnectionError:
        pass
    finally:
        writer.close()


async def _Bridge(app_reader, app_writer, host: str, server_port: int) -> None:
    try:
        request = await app_reader.readuntil(b"\r\n\r\n")
        server_reader, server_writer = await asyncio.open_connection(host, server_port, limit=HEAD_LIMIT)
    except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, OSError):
        app_writer.close()  # no request, or no server (yet): the app retries
        return
    server_writer.write(Rename(request, APP, SERVER))
    await server_writer.drain()
    try:
        answer = await server_reader.readuntil(b"\r\n\r\n")
    except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError):
        app_writer.close()
        server_writer.close()
        return
    app_writer.write(Rename(answer, SERVER, APP))
    await app_writer.drain()
    await asyncio.gather(_Copy(app_reader, server_writer), _Copy(server_reader, app_writer))


async def Serve(port: int, server_port: int, host: str = "127.0.0.1", ready=None) -> None:
    """Bridges ``host:port`` to the sm-drake live view at ``host:server_port`` until cancelled;
    ``ready()`` is called once it listens."""
    bridge = await asyncio.start_server(
        lambda r, w: _Bridge(r, w, host, server_port), host, port, limit=HEAD_LIMIT
    )
    async with bridge:
        if ready is not None:
            ready()
        await bridge.serve_forever()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("port", type=int, help="the port the app connects to")
    parser.add_argument("server_port", type=int, help="the port of sm-drake's live view (--port)")
    parser.add_argument("--host", default="127.0.0.1", help="both ports' address (default: 127.0.0.1)")
    args = parser.parse_args()
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(
            Serve(args.port, args.server_port, args.host, ready=lambda: print("bridging", flush=True))
        )


if __name__ == "__main__":
    main()
