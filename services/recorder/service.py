"""Queues raw samples from zenoh's thread, decodes and writes them in the service loop.

The zenoh callback only appends bytes to a deque, so a slow disk never stalls zenoh; nothing is
dropped (the queue is unbounded and publishers of recorded streams block on congestion).
"""

from __future__ import annotations

import collections
import threading
import time

import msgspec
import zenoh

from common import streams, viewer
from common.clock import now_ns
from common.mcap_io import McapWriter
from common.messages import ClockOffsets, CorruptFrame, unframe
from common.service import Service
from common.streams import any_decoder
from services.recorder.config import RecorderConfig


class RecorderService(Service[RecorderConfig]):
    name = "recorder"
    config_type = RecorderConfig

    def start(self) -> None:
        # every stream of its own rig, each by its name (not myolink/**), or what the config says
        self.key_exprs = (
            [self.config.key_expr] if self.config.key_expr else streams.every_key_expr(self.bus.rig)
        )
        path = self.config.out.format(time=time.strftime("%Y%m%d-%H%M%S"), rig=self.bus.rig)
        self.writer = McapWriter(
            path,
            flush_interval_s=self.config.flush_interval_s,
            compression_level=self.config.zstd_level,
            info={"rig": self.bus.rig},
        )
        self.log.info(
            "recording %s into %s",
            self.config.key_expr or f"{len(self.key_exprs)} streams of rig {self.bus.rig}",
            path,
        )
        self._queue: collections.deque[tuple[str, bytes, int]] = collections.deque()
        for key_expr in self.key_exprs:
            self.bus.subscribe_raw(key_expr, self._on_sample)
        self._alive: set[str] = set()
        self._stop_clock = threading.Event()
        if self.config.clock_period_s > 0:
            self.bus.watch_alive(lambda svc, up, _t: self._alive.add(svc) if up else self._alive.discard(svc))
            self._offsets = self.bus.publisher(streams.CLOCK_OFFSETS)
            self._clock_thread = threading.Thread(target=self._measure_clocks, name="clocksync", daemon=True)
            self._clock_thread.start()

    def _measure_clocks(self) -> None:
        """Every clock_period_s: the bus's live offset to each live service, recorded on
        clock/offsets (it comes back through our own subscription, so it lands in the file like any
        message), for `myolink latency` to map every host's stamps onto this clock."""
        while not self._stop_clock.wait(self.config.clock_period_s):
            now = self.bus.clock()
            msg = ClockOffsets(reference=self.name)
            for service in sorted(self._alive - {self.name}):
                self.bus.clocks.want(service)
                remote = self.bus.clocks.get(service)
                if remote is not None:
                    msg.offset_ns[service] = remote.offset_at(now)
                    msg.rtt_ns[service] = remote.samples[-1].rtt_ns
                    msg.uncertainty_ns[service] = remote.uncertainty_at(now)
                    msg.drift_ppm[service] = round(remote.drift_ppm, 3)
            if msg.offset_ns:
                self._offsets.put(msg)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.append((str(sample.key_expr), sample.payload.to_bytes(), now_ns()))

    def _write_pending(self) -> None:
        counters, writer, clock_of = self.bus.counters, self.writer, self.bus.clocks.get
        decode, encode, with_views = any_decoder.decode, msgspec.json.encode, self.config.viewer_channels
        write, write_derived, has_views = writer.write, writer.write_derived, viewer.has_views
        queue = self._queue
        received = written = 0
        try:
            while queue:
                key, payload, recv_ns = queue.popleft()
                received += 1
                try:
                    msg = decode(unframe(payload))
                except CorruptFrame as e:
                    self.bus.reject("integrity", key, e)
                    continue
                except (msgspec.DecodeError, msgspec.ValidationError) as e:
                    self.bus.reject("decode", key, e)
                    continue
                h = msg.header
                # publish time: the source stamp on our clock (through its offset; until one is
                # known, the receive time), so a viewer's timeline is right across hosts
                source = clock_of(h.hops[0].service) if h.hops else None
                stamp = h.stamp_ns - source.offset_at(recv_ns) if source is not None else recv_ns
                msg_type = type(msg)
                write(key, msg_type.__name__, encode(msg), recv_ns, stamp, h.seq)
                written += 1
                if with_views and has_views(msg_type):
                    for topic, schema, data in viewer.derived(key, msg, recv_ns + writer.wall_offset_ns):
                        write_derived(topic, schema, data, recv_ns)
        finally:  # counted once per batch, not twice per message
            if received:
                counters.add("received", received)
            if written:
                counters.add("written", written)

    def step(self, now: int) -> None:
        self._write_pending()
        self.writer.maybe_flush(now)

    def gauges(self) -> dict[str, float]:
        return {"queue_depth": float(len(self._queue))}

    def stop(self) -> None:
        self._stop_clock.set()
        self._write_pending()
        self.writer.close()
        self.log.info("wrote %d messages to %s", self.writer.count, self.writer.path)
