"""Republishes recorded messages at their recorded times (scaled by `speed`).

Sample payloads go out bit-identical; only header stamps are shifted (when `restamp` is on) from
the recording's clock onto ours, so latency measured downstream of a replay still means something.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

from common import keys
from common.bus import Publisher
from common.clock import now_ns
from common.mcap_io import McapReader, RecordedMessage
from common.messages import Message, encode
from common.service import Service
from services.replay.config import ReplayConfig


def shift_stamps(msg: Message, to_new: Callable[[int], int]) -> None:
    h = msg.header
    h.stamp_ns = to_new(h.stamp_ns)
    for o in h.origin:
        o.stamp_ns = to_new(o.stamp_ns)
    for hop in h.hops:
        hop.recv_ns = to_new(hop.recv_ns)
        if hop.send_ns >= 0:
            hop.send_ns = to_new(hop.send_ns)


class ReplayService(Service[ReplayConfig]):
    name = "replay"
    config_type = ReplayConfig

    def start(self) -> None:
        if not self.config.file:
            raise ValueError("replay needs a file: myolink replay FILE.mcap")
        if self.config.speed <= 0:
            raise ValueError(f"speed must be positive, got {self.config.speed}")
        self._path = Path(self.config.file)
        self._publishers: dict[str, Publisher] = {}
        self._begin(now_ns() + int(self.config.start_delay_s * 1e9))
        self.replayed = 0

    def _begin(self, start_ns: int) -> None:
        self._reader = McapReader(self._path)
        self._messages: Iterator[RecordedMessage] = self._reader.messages()
        self._pending = next(self._messages, None)
        if self._pending is None:
            raise ValueError(f"{self._path}: no messages to replay ({self._reader.report.error or 'empty'})")
        self._start_ns = start_ns
        self._t0_log = self._pending.log_time_ns
        self._t0_mono: int | None = None

    def _scheduled_ns(self, m: RecordedMessage) -> int:
        return self._start_ns + int((m.log_time_ns - self._t0_log) / self.config.speed)

    def _publish(self, m: RecordedMessage) -> None:
        _, stream = keys.stream_of(m.key)
        if any(stream.startswith(p) for p in self.config.exclude):
            return
        msg = m.decode()
        if self.config.restamp:
            if self._t0_mono is None:
                self._t0_mono = self._t0_log - self._reader.report.wall_minus_monotonic_ns
            t0, start, speed = self._t0_mono, self._start_ns, self.config.speed
            shift_stamps(msg, lambda t: start + int((t - t0) / speed))
        pub = self._publishers.get(stream)
        if pub is None:
            pub = self._publishers[stream] = self.bus.publisher(stream)
        pub.put_encoded(encode(msg))
        self.replayed += 1

    def step(self, now_ns: int) -> None:
        while self._pending is not None and self._scheduled_ns(self._pending) <= now_ns:
            self._publish(self._pending)
            self._pending = next(self._messages, None)
        if self._pending is None:
            if self._reader.report.error:
                self.log.warning("%s ends early: %s", self._path, self._reader.report.error)
            if self.config.loop:
                self._begin(now_ns)
            else:
                self.log.info("replayed %d messages from %s", self.replayed, self._path)
                self.finished = True

    def gauges(self) -> dict[str, float]:
        return {"replayed": float(self.replayed)}
