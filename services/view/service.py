"""Live view: the zenoh streams, as they happen, in Foxglove (foxglove-sdk's WebSocket server).

Every key is forwarded on a channel of the same name with the message's JSON Schema and JSON
encoding, exactly as the recorder writes them, so a layout built on a live run opens a recording
too. Streams whose samples travel as packed bytes get a plottable companion channel:
`<rig>/view/emg` carries each sEMG block's per-channel RMS. Each channel is thinned to
`max_rate_hz`, so the browser keeps up.
"""

from __future__ import annotations

import collections

import msgspec
import numpy as np

from common import keys
from common.messages import CorruptFrame, EmgBlock, json_schema, unframe
from common.service import Service
from common.streams import TYPES_BY_NAME, any_decoder
from services.view.config import ViewConfig

EMG_VIEW = "view/emg"


class ViewService(Service[ViewConfig]):
    name = "view"
    config_type = ViewConfig

    def start(self) -> None:
        import foxglove

        self._fg = foxglove
        c = self.config
        self.server = foxglove.start_server(name=f"myolink {self.bus.rig}", host=c.host, port=c.port)
        self.log.info(
            "Foxglove live view on ws://%s:%d (open it in Foxglove: Open connection)",
            c.host,
            self.server.port,
        )
        self._channels: dict[str, object] = {}
        self._last_ns: dict[str, int] = {}
        self._queue: collections.deque[tuple[str, bytes]] = collections.deque(maxlen=20_000)
        self._min_gap_ns = int(1e9 / c.max_rate_hz) if c.max_rate_hz > 0 else 0
        self.bus.subscribe_raw(
            c.key_expr, lambda s: self._queue.append((str(s.key_expr), s.payload.to_bytes()))
        )

    def _channel(self, topic: str, type_name: str):
        ch = self._channels.get(topic)
        if ch is None:
            schema = self._fg.Schema(name=type_name, encoding="jsonschema",
                                     data=msgspec.json.encode(json_schema(TYPES_BY_NAME[type_name])))  # fmt: skip
            ch = self._channels[topic] = self._fg.Channel(topic, schema=schema, message_encoding="json")
        return ch

    def step(self, now: int) -> None:
        counters = self.bus.counters
        while self._queue:
            key, payload = self._queue.popleft()
            counters.add("received")
            if self._min_gap_ns and now - self._last_ns.get(key, 0) < self._min_gap_ns:
                counters.add("thinned")
                continue
            try:
                msg = any_decoder.decode(unframe(payload))
            except (CorruptFrame, msgspec.DecodeError, msgspec.ValidationError) as e:
                self.bus.reject("decode", key, e)
                continue
            self._last_ns[key] = now
            type_name = type(msg).__name__
            self._channel(key, type_name).log(msgspec.json.encode(msg), log_time=now)
            counters.add("forwarded")
            if isinstance(msg, EmgBlock):
                self._emg_view(key, msg, now)

    def _emg_view(self, key: str, msg: EmgBlock, t: int) -> None:
        rig, _ = keys.stream_of(key)
        topic = keys.key(rig, EMG_VIEW)
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channels[topic] = self._fg.Channel(topic)  # schemaless JSON
        samples = msg.samples.to_numpy().astype(np.float64)
        rms = np.sqrt((samples**2).mean(axis=0))
        ch.log({"stamp_ns": msg.header.stamp_ns, "rms": rms.round(6).tolist(),
                **{f"ch{i}": float(v) for i, v in enumerate(rms)}}, log_time=t)  # fmt: skip

    def gauges(self) -> dict[str, float]:
        return {"port": float(self.server.port), "channels": float(len(self._channels)),
                "queue_depth": float(len(self._queue))}  # fmt: skip

    def stop(self) -> None:
        self.server.stop()
