"""Live view: the zenoh streams, as they happen, in Foxglove (our own WebSocket server).

Every key is forwarded on a channel of the same name with the message's JSON Schema and JSON
encoding, exactly as the recorder writes them, and with the same derived channels for viewers
(`common/viewer.py`: per-channel sEMG RMS, the robot's 3D scene, fingertip force arrows), so a
layout built on a live run opens a recording too. Log times are Unix time, as in recordings.
Each channel carries at most `max_rate_hz`, on a drift-free schedule, and always its newest
message. The server (`foxglove_ws.py`) speaks `foxglove.websocket.v1` and `foxglove.sdk.v1`.
"""

from __future__ import annotations

import collections

import msgspec

from common import keys, streams, viewer
from common.clock import wall_minus_monotonic_ns
from common.messages import CorruptFrame, unframe
from common.service import Service
from common.streams import any_decoder
from services.view.config import ViewConfig
from services.view.foxglove_ws import FoxgloveServer


class ViewService(Service[ViewConfig]):
    name = "view"
    config_type = ViewConfig

    def loop_rate_hz(self) -> float:
        # twice the per-channel rate, so a channel's schedule is met within half its period
        return max(self.config.rate_hz, 2 * self.config.max_rate_hz)

    def start(self) -> None:
        c = self.config
        self.server = FoxgloveServer(c.host, c.port, f"myolink {self.bus.rig}")
        self.server.start()
        self.log.info("Foxglove live view on ws://%s:%d (Foxglove: Open connection → Foxglove WebSocket)",
                      c.host, self.server.port)  # fmt: skip
        self._wall_minus_mono = wall_minus_monotonic_ns()
        self._channels: dict[str, int] = {}
        self._newest: dict[str, bytes] = {}  # per key, the newest payload not yet forwarded
        self._due_ns: dict[str, int] = {}
        self._queue: collections.deque[tuple[str, bytes]] = collections.deque(maxlen=50_000)
        self._gap_ns = int(1e9 / c.max_rate_hz) if c.max_rate_hz > 0 else 0
        self._every = tuple(c.unthinned)
        for key_expr in [c.key_expr] if c.key_expr else streams.every_key_expr(self.bus.rig):
            self.bus.subscribe_raw(
                key_expr, lambda s: self._queue.append((str(s.key_expr), s.payload.to_bytes()))
            )

    def _channel(self, topic: str, schema: viewer.ChannelSchema) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._channels[topic] = self.server.add_channel(
                topic,
                schema.name,
                schema.text,
                encoding=schema.encoding,
                schema_encoding=schema.schema_encoding,
            )
        return cid

    def step(self, now: int) -> None:
        counters = self.bus.counters
        while self._queue:
            key, payload = self._queue.popleft()
            counters.add("received")
            if self._unthinned(key):  # events: every one, in order
                self._forward(key, payload, now)
                continue
            if key in self._newest:
                counters.add("thinned")  # replaced by a newer one before its turn
            self._newest[key] = payload
        for key in list(self._newest):
            due = self._due_ns.get(key, 0)
            if now < due and not self._unthinned(key):
                continue
            # drift-free: the next turn is a period after this one's, not after `now`
            self._due_ns[key] = max(due + self._gap_ns, now - self._gap_ns)
            self._forward(key, self._newest.pop(key), now)

    def _unthinned(self, key: str) -> bool:
        _, stream = keys.stream_of(key)
        return stream.startswith(self._every)

    def _forward(self, key: str, payload: bytes, now: int) -> None:
        try:
            msg = any_decoder.decode(unframe(payload))
        except (CorruptFrame, msgspec.DecodeError, msgspec.ValidationError) as e:
            self.bus.reject("decode", key, e)
            return
        log_time = now + self._wall_minus_mono
        self.server.send(self._channel(key, viewer.schema_of(type(msg))), log_time, msgspec.json.encode(msg))
        self.bus.counters.add("forwarded")
        for topic, schema, data in viewer.derived(key, msg, log_time):
            self.server.send(self._channel(topic, schema), log_time, data)

    def gauges(self) -> dict[str, float]:
        return {"port": float(self.server.port), "channels": float(len(self._channels)),
                "clients": float(len(self.server.clients)), "queue_depth": float(len(self._queue)),
                "frames_dropped": float(self.server.dropped)}  # fmt: skip

    def stop(self) -> None:
        self.server.stop()
