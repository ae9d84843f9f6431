"""A Foxglove WebSocket server that speaks both `foxglove.websocket.v1` and `foxglove.sdk.v1`.

foxglove-sdk's own server accepts only `foxglove.sdk.v1*`, which shuts out Foxglove Studio 1.x,
older Lichtblick and `@foxglove/ws-protocol`'s client; the two subprotocols are the same on the
wire for what we use (server info, advertised channels with inline schemas, subscriptions and
message data), so one small server serves both. The protocol (ws-protocol's spec):

- server → client, text: `serverInfo`, `advertise` (channels: id, topic, encoding, schemaName,
  schema, schemaEncoding), `unadvertise`;
- client → server, text: `subscribe` ([{id, channelId}]), `unsubscribe` ([ids]);
- server → client, binary `messageData`: u8 opcode 1 | u32 LE subscription id | u64 LE log time
  (Unix ns) | payload.

It runs in its own thread with its own asyncio loop; `send` may be called from any thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import struct
import threading
import uuid
from dataclasses import dataclass

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
MESSAGE_DATA = 0x01
OUTBOX = 2000  # frames queued per client before newer ones are dropped (counted)
log = logging.getLogger("myolink.view.ws")


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    encoding: str  # "json" | "protobuf"
    schema_name: str
    schema: str  # JSON Schema text, or a base64 FileDescriptorSet for protobuf
    schema_encoding: str  # "jsonschema" | "protobuf"

    def advertisement(self) -> dict:
        return {"id": self.id, "topic": self.topic, "encoding": self.encoding, "schemaName": self.schema_name,
                "schema": self.schema, "schemaEncoding": self.schema_encoding}  # fmt: skip


class _Client:
    def __init__(self, ws) -> None:
        self.ws = ws
        self.subscriptions: dict[int, int] = {}  # channel id → subscription id
        self.outbox: asyncio.Queue[str | bytes] = asyncio.Queue(maxsize=OUTBOX)

    async def write(self) -> None:
        """Send what is queued, in order, while the connection lasts."""
        with contextlib.suppress(Exception):  # closed: _handle forgets the client
            while True:
                await self.ws.send(await self.outbox.get())

    def offer(self, data: str | bytes) -> bool:
        try:
            self.outbox.put_nowait(data)
            return True
        except asyncio.QueueFull:  # a browser this far behind gets the next one instead
            return False


class FoxgloveServer:
    def __init__(self, host: str, port: int, name: str) -> None:
        self.host, self.port, self.name = host, port, name
        self.channels: dict[int, Channel] = {}
        self.clients: set[_Client] = set()
        self.sent = 0
        self.dropped = 0  # frames not sent because a client's buffer was full (a slow browser)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="foxglove-ws", daemon=True)

    # -- any thread ------------------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise OSError(
                f"the Foxglove WebSocket server cannot listen on {self.host}:{self.port}: {self._error}"
            )

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(5.0)

    def add_channel(self, topic: str, schema_name: str, schema: str, *, encoding: str = "json",
                    schema_encoding: str = "jsonschema") -> int:  # fmt: skip
        ch = Channel(len(self.channels) + 1, topic, encoding, schema_name, schema, schema_encoding)
        self.channels[ch.id] = ch
        self._call(self._advertise, [ch])
        return ch.id

    def send(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        self._call(self._fanout, channel_id, log_time_ns, payload)

    def _call(self, fn, *args) -> None:
        if self._loop is not None and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed under us at shutdown
                self._loop.call_soon_threadsafe(fn, *args)

    # -- the server's loop -----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as e:  # reported to start()
            self._error = e
            self._ready.set()

    async def _serve(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()

        def choose(_conn, offered: list[str]) -> str | None:
            return next((p for p in offered if p in SUBPROTOCOLS), None)

        async with serve(self._handle, self.host, self.port, subprotocols=list(SUBPROTOCOLS),
                         select_subprotocol=choose, max_size=None, compression=None) as server:  # fmt: skip
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._stop.wait()

    async def _handle(self, ws) -> None:
        client = _Client(ws)
        await ws.send(json.dumps({"op": "serverInfo", "name": self.name, "capabilities": [],
                                  "supportedEncodings": ["json", "protobuf"], "metadata": {},
                                  "sessionId": uuid.uuid4().hex}))  # fmt: skip
        if self.channels:
            await ws.send(
                json.dumps(
                    {"op": "advertise", "channels": [c.advertisement() for c in self.channels.values()]}
                )
            )
        self.clients.add(client)
        writer = asyncio.create_task(client.write())
        try:
            async for raw in ws:
                if isinstance(raw, str):
                    self._on_request(client, raw)
        except Exception as e:  # a client that drops or sends garbage must not stop the server
            log.debug("client %s gone: %r", ws.remote_address, e)
        finally:
            self.clients.discard(client)
            writer.cancel()

    def _on_request(self, client: _Client, raw: str) -> None:
        try:
            request = json.loads(raw)
            op = request.get("op")
            if op == "subscribe":
                for sub in request["subscriptions"]:
                    if int(sub["channelId"]) in self.channels:
                        client.subscriptions[int(sub["channelId"])] = int(sub["id"])
            elif op == "unsubscribe":
                ids = {int(i) for i in request["subscriptionIds"]}
                client.subscriptions = {c: s for c, s in client.subscriptions.items() if s not in ids}
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            log.warning("bad request from a Foxglove client (%s): %s", e, raw[:200])

    def _advertise(self, channels: list[Channel]) -> None:
        text = json.dumps({"op": "advertise", "channels": [c.advertisement() for c in channels]})
        for client in list(self.clients):
            client.offer(text)

    def _fanout(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        for client in list(self.clients):
            sub = client.subscriptions.get(channel_id)
            if sub is None:
                continue
            if client.offer(struct.pack("<BIQ", MESSAGE_DATA, sub, log_time_ns) + payload):
                self.sent += 1
            else:
                self.dropped += 1
