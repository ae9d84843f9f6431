"""Plays a myolink MCAP recording back on a clock: which messages are due now, re-encoded.

Used by the replay service (everything) and by acquisition's `mcap` source (sensor streams only).
Payloads stay bit-identical; with `restamp` the header stamps move from the recording's clock
onto ours (scaled by `speed`), so latency measured downstream still means something.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

from common import keys
from common.errors import UserError
from common.mcap_io import McapReader, RecordedMessage
from common.messages import Message, encode


def shift_stamps(msg: Message, to_new: Callable[[int], int]) -> None:
    h = msg.header
    h.stamp_ns = to_new(h.stamp_ns)
    for o in h.origin:
        o.stamp_ns = to_new(o.stamp_ns)
    for hop in h.hops:
        hop.recv_ns = to_new(hop.recv_ns)
        if hop.send_ns >= 0:
            hop.send_ns = to_new(hop.send_ns)


class Player:
    def __init__(
        self,
        path: str | Path,
        *,
        speed: float = 1.0,
        restamp: bool = True,
        include: tuple[str, ...] = (),
        exclude: tuple[str, ...] = (),
        loop: bool = False,
    ) -> None:
        if speed <= 0:
            raise UserError(f"speed must be positive, got {speed}")
        self.path = Path(path)
        self.speed, self.restamp, self.loop = speed, restamp, loop
        self.include, self.exclude = include, exclude
        self.played = 0
        self.finished = False
        self.error = ""
        self._reader: McapReader | None = None

    def start(self, start_ns: int) -> None:
        self._reader = McapReader(self.path)
        self._messages: Iterator[RecordedMessage] = self._reader.messages()
        self._pending = next(self._messages, None)
        if self._pending is None:
            raise UserError(f"{self.path}: no messages to play ({self._reader.report.error or 'empty'})")
        self._start_ns = start_ns
        self._t0_log = self._pending.log_time_ns
        self._t0_mono = self._t0_log - self._reader.report.wall_minus_monotonic_ns

    def _wanted(self, stream: str) -> bool:
        if self.include and not stream.startswith(self.include):
            return False
        return not stream.startswith(self.exclude)

    def due(self, now_ns: int) -> Iterator[tuple[str, bytes]]:
        """(stream, encoded message) for every message scheduled at or before now_ns."""
        while self._pending is not None:
            m = self._pending
            if self._start_ns + int((m.log_time_ns - self._t0_log) / self.speed) > now_ns:
                return
            self._pending = next(self._messages, None)
            _, stream = keys.stream_of(m.key)
            if self._wanted(stream):
                yield stream, self._encode(m)
                self.played += 1
        self.error = self._reader.report.error
        if self.loop:
            self.start(now_ns)
        else:
            self.finished = True

    def _encode(self, m: RecordedMessage) -> bytes:
        msg = m.decode()
        if self.restamp:
            t0, start, speed = self._t0_mono, self._start_ns, self.speed
            shift_stamps(msg, lambda t: start + int((t - t0) / speed))
        return encode(msg)
