"""A server of Foxglove's WebSocket protocol, the part a live view needs: the server's
channels advertised, clients' subscriptions, and message data sent to the subscribers.

The protocol (Foxglove's ``ws-protocol`` specification): a client opens a websocket offering
the subprotocol ``foxglove.websocket.v1`` (the Foxglove app and most clients) or
``foxglove.sdk.v1`` (the newer app); the server answers with a ``serverInfo`` and an
``advertise`` of its channels (JSON text), the client subscribes to channels by id
(``subscribe``/``unsubscribe``), and each message of a subscribed channel is a binary frame:
opcode 1, the subscription id (uint32), the log time (uint64 ns) and the payload, little
endian. This server advertises no capability beyond that (no client publishing, parameters or
services), so a client has nothing else to ask.

Who may connect: :func:`fleet.runtime.http_guard.refused` checks every handshake (``Host``
this server's address, ``Origin`` none, this address or one of ``origins``: the Foxglove web
app's by default), 403 otherwise; a client that offers neither subprotocol is closed with
1002 (protocol error) and a reason. Closing the server sends every client a close frame
(1001, going away). A client that reads slower than the run writes loses its oldest messages
(a bounded queue each), never the server's memory.

It runs its own event loop in a thread: :meth:`FoxgloveServer.log` may be called from any
thread (the bus's callbacks)."""

from __future__ import annotations

import asyncio
import base64
import http
import json
import struct
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from fleet.runtime.http_guard import refused

__all__ = ["FOXGLOVE_APP_ORIGINS", "SUBPROTOCOLS", "ChannelSpec", "FoxgloveServer"]

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
FOXGLOVE_APP_ORIGINS = ("https://app.foxglove.dev",)  # the Foxglove web app's pages
QUEUE = 1024  # messages waiting per client before its oldest are dropped
_MESSAGE_DATA = 1
_HEAD = struct.Struct("<BIQ")


@dataclass(frozen=True)
class ChannelSpec:
    """A channel: its topic, message encoding (``protobuf``, ``json``) and schema (name,
    encoding, bytes)."""

    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes


class _Client:
    __slots__ = ("queue", "subs", "ws")

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.subs: dict[int, int] = {}  # channel id -> subscription id
        self.queue: asyncio.Queue[bytes] = asyncio.Queue(QUEUE)


class FoxgloveServer:
    """Serves ``channels`` (ids 1, 2, ... in order) as ``name`` on ``host``:``port`` (0: any
    free port; :attr:`port` is the one taken) to the pages of ``origins`` and non-browser
    clients."""

    def __init__(self, name: str, channels: Sequence[ChannelSpec], host: str = "127.0.0.1",
                 port: int = 0, origins: Iterable[str] = FOXGLOVE_APP_ORIGINS,
                 start_timeout: float = 30.0) -> None:
        self.name = name
        self.host = host
        self.origins = tuple(origins)
        self.channels = {i + 1: c for i, c in enumerate(channels)}
        self.by_topic = {c.topic: i for i, c in self.channels.items()}
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.port = 0
        self._thread = threading.Thread(target=self._run, args=(port,), name="foxglove-ws",
                                        daemon=True)
        self._thread.start()
        if not self._ready.wait(start_timeout):
            raise TimeoutError(f"the Foxglove server did not start within {start_timeout:g} s")
        if self._error is not None:
            raise self._error

    # -- the server's thread ---------------------------------------------------------------

    def _run(self, port: int) -> None:
        try:
            asyncio.run(self._main(port))
        except BaseException as e:  # noqa: BLE001 - said to the starting thread
            self._error = e
            self._ready.set()

    async def _main(self, port: int) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        from websockets.typing import Subprotocol

        def pick(connection: Any, offered: Sequence[Subprotocol]) -> Subprotocol | None:
            """The first subprotocol the client offers that this server speaks (None: the
            handshake goes on without one, and :meth:`_serve` closes it with the reason)."""
            return next((p for p in offered if p in SUBPROTOCOLS), None)

        async with serve(self._serve, self.host, port,
                         subprotocols=[Subprotocol(p) for p in SUBPROTOCOLS],
                         process_request=self._check, select_subprotocol=pick,
                         compression=None, max_size=1 << 20) as server:
            self.port = int(next(iter(server.sockets)).getsockname()[1])
            self._ready.set()
            await self._stop.wait()
            await asyncio.gather(*(c.ws.close(1001, "the run is over")
                                   for c in list(self._clients)), return_exceptions=True)
            server.close(close_connections=False)
            await server.wait_closed()

    def _check(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        why = refused(request.headers, self.host, self.port, self.origins)
        if why is None:
            return None
        return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(),
                        f"refused: {why}\n".encode())

    async def _serve(self, ws: Any) -> None:
        if ws.subprotocol not in SUBPROTOCOLS:
            await ws.close(1002, f"offer the subprotocol {SUBPROTOCOLS[0]}")
            return
        try:
            await self._greet(ws)
        except Exception:  # the client went away at once
            return
        client = _Client(ws)
        self._clients.add(client)
        sender = asyncio.create_task(self._send(client))
        try:
            async for text in ws:
                if isinstance(text, str):
                    await self._on_text(client, text)
        except Exception:  # the client went away without a close frame: nothing to answer
            pass
        finally:
            self._clients.discard(client)
            sender.cancel()

    async def _greet(self, ws: Any) -> None:
        """The server's info and its channels, as the protocol opens."""
        await ws.send(json.dumps({
            "op": "serverInfo", "name": self.name, "capabilities": [],
            "supportedEncodings": [], "metadata": {"fg-library": "fleet"},
            "sessionId": str(time.time_ns())}))
        await ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": i, "topic": c.topic, "encoding": c.encoding, "schemaName": c.schema_name,
             "schemaEncoding": c.schema_encoding,
             "schema": (c.schema.decode() if c.schema_encoding in ("jsonschema", "json")
                        else base64.b64encode(c.schema).decode())}
            for i, c in self.channels.items()]}))

    async def _on_text(self, client: _Client, text: str) -> None:
        try:
            msg = json.loads(text)
            op = msg["op"]
            if op == "subscribe":
                for s in msg["subscriptions"]:
                    sub, channel = int(s["id"]), int(s["channelId"])
                    if channel in self.channels:
                        client.subs[channel] = sub
            elif op == "unsubscribe":
                gone = {int(i) for i in msg["subscriptionIds"]}
                client.subs = {c: s for c, s in client.subs.items() if s not in gone}
            else:
                raise ValueError(f"this server takes subscribe and unsubscribe, not {op!r}")
        except (ValueError, KeyError, TypeError) as e:
            await client.ws.send(json.dumps({"op": "status", "level": 1,
                                             "message": f"ignored: {e}"}))

    @staticmethod
    async def _send(client: _Client) -> None:
        try:
            while True:
                frame = await client.queue.get()
                await client.ws.send(frame)
        except Exception:  # the connection closed: its reader ends the client
            pass

    def _fan_out(self, channel: int, log_time: int, data: bytes) -> None:
        for client in list(self._clients):
            sub = client.subs.get(channel)
            if sub is None:
                continue
            if client.queue.full():
                client.queue.get_nowait()  # the oldest goes
            client.queue.put_nowait(_HEAD.pack(_MESSAGE_DATA, sub, log_time) + data)

    # -- any thread ------------------------------------------------------------------------

    def log(self, topic: str, data: bytes, log_time: int) -> None:
        """Send ``data`` on ``topic`` (log time ``log_time`` ns) to its subscribers."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._fan_out, self.by_topic[topic], log_time,
                                      bytes(data))
        except RuntimeError:  # the loop closed meanwhile
            pass

    def stop(self, timeout: float = 10.0) -> None:
        """Close every client (a close frame each) and the server."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(stop.set)
            except RuntimeError:
                pass
        self._thread.join(timeout)
