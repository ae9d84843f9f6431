"""Queues raw samples from zenoh's thread, decodes and writes them in the service loop.

The zenoh callback only appends bytes to a deque, so a slow disk never stalls zenoh; nothing is
dropped (the queue is unbounded and publishers of recorded streams block on congestion).
"""

from __future__ import annotations

import collections
import time

import msgspec
import zenoh

from common.clock import now_ns
from common.mcap_io import McapWriter
from common.messages import any_decoder
from common.service import Service
from services.recorder.config import RecorderConfig


class RecorderService(Service[RecorderConfig]):
    name = "recorder"
    config_type = RecorderConfig

    def start(self) -> None:
        path = self.config.out.format(time=time.strftime("%Y%m%d-%H%M%S"), rig=self.bus.rig)
        self.writer = McapWriter(
            path, flush_interval_s=self.config.flush_interval_s, info={"rig": self.bus.rig}
        )
        self.log.info("recording %s into %s", self.config.key_expr, path)
        self._queue: collections.deque[tuple[str, bytes, int]] = collections.deque()
        self.bus.subscribe_raw(self.config.key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.append((str(sample.key_expr), sample.payload.to_bytes(), now_ns()))

    def _write_pending(self) -> None:
        counters = self.bus.counters
        while self._queue:
            key, payload, recv_ns = self._queue.popleft()
            counters.add("received")
            try:
                msg = any_decoder.decode(payload)
            except (msgspec.DecodeError, msgspec.ValidationError) as e:
                self.bus.reject("decode", key, e)
                continue
            h = msg.header
            self.writer.write(key, type(msg).__name__, msgspec.json.encode(msg), recv_ns, h.stamp_ns, h.seq)
            counters.add("written")

    def step(self, now_ns: int) -> None:
        self._write_pending()
        self.writer.maybe_flush(now_ns)

    def gauges(self) -> dict[str, float]:
        return {"queue_depth": float(len(self._queue))}

    def stop(self) -> None:
        self._write_pending()
        self.writer.close()
        self.log.info("wrote %d messages to %s", self.writer.count, self.writer.path)
