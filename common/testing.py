"""A fake bus for in-process service tests: injected messages, a clock the test moves.

A service runs against `FakeBus` exactly as against the real one (publisher, subscribe,
answer/ask, counters, clock), without zenoh: a unit test constructs the service, calls `start()`,
injects messages with `inject()`, moves `clock` and calls `step(now)` itself, then reads what was
published with `published()`. Injected messages go through the real codec and content checks,
so a message the real bus would reject is rejected here too (and counted). Integration tests use
real sessions instead (tests/procs.py).
"""

from __future__ import annotations

import collections
import logging
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import msgspec

from common.clocksync import OffsetTracker
from common.faults import FaultInjector
from common.health import BurstLog, Counters
from common.messages import BadMessage, CorruptFrame, Message, encode, unframe
from common.streams import Stream

M = TypeVar("M", bound=Message)
log = logging.getLogger("myolink.fakebus")


class FakeClock:
    """CLOCK_MONOTONIC as the test says it is (ns)."""

    def __init__(self, start_ns: int = 1_000_000_000) -> None:
        self.ns = start_ns

    def __call__(self) -> int:
        return self.ns

    def advance(self, seconds: float) -> int:
        self.ns += round(seconds * 1e9)
        return self.ns


class FakePublisher(Generic[M]):
    def __init__(self, bus: FakeBus, stream: Stream[M]) -> None:
        self.stream = stream.name
        self.type = stream.type
        self.key = f"myolink/{bus.rig}/{stream.name}"
        self._bus = bus
        self._seq = 0

    def put(self, msg: M) -> None:
        if not isinstance(msg, self.type):
            raise TypeError(f"{self.stream} carries {self.type.__name__}, not {type(msg).__name__}")
        msg.header.seq = self._seq
        self._seq += 1
        if not msg.header.stamp_ns:
            msg.header.stamp_ns = self._bus.clock()
        self.put_encoded(encode(msg))

    def put_encoded(self, payload: bytes) -> None:
        self._bus.sent.setdefault(self.stream, []).append(payload)
        self._bus.counters.add("published")

    def wait_matched(self, timeout_s: float) -> bool:
        return True


class FakeSubscription(Generic[M]):
    def __init__(self, bus: FakeBus, stream: Stream[M], handler: Callable[[M], None] | None, queue_size: int):
        self.stream = stream.name
        self._stream = stream
        self._bus = bus
        self._decode = msgspec.msgpack.Decoder(stream.type).decode
        self._handler = handler
        self._queue: collections.deque[M] = collections.deque(maxlen=queue_size)
        self.last_recv_ns: int | None = None
        self.latest: M | None = None

    def deliver(self, payload: bytes, name: str) -> None:
        bus = self._bus
        bus.counters.add("received")
        try:
            msg = self._decode(unframe(payload))
            msg.check()
        except CorruptFrame as e:
            return bus.reject("integrity", name, e)
        except (msgspec.DecodeError, msgspec.ValidationError) as e:
            return bus.reject("decode", name, e)
        except (BadMessage, ValueError, TypeError) as e:
            return bus.reject("invalid", name, e)
        self.last_recv_ns = bus.clock()
        self.latest = msg
        if self._handler is None:
            self._queue.append(msg)
        else:
            self._handler(msg)

    @property
    def depth(self) -> int:
        return len(self._queue)

    def drain(self) -> list[M]:
        out = list(self._queue)
        self._queue.clear()
        return out

    def age_ns(self, now: int | None = None) -> int | None:
        if self.last_recv_ns is None:
            return None
        return (self._bus.clock() if now is None else now) - self.last_recv_ns

    def undeclare(self) -> None:
        self._bus.subscriptions.remove(self)


class FakeBus:
    """Stands in for common.bus.Bus for one service of one rig."""

    def __init__(self, *, rig: str = "test", service: str = "svc", clock: FakeClock | None = None) -> None:
        self.rig = rig
        self.service = service
        self.clock = clock or FakeClock()
        self.counters = Counters()
        self.burst_log = BurstLog(log)
        self.faults = FaultInjector([], self.counters, seed=0)
        self.clocks = OffsetTracker(self.ask, self.clock, own=service)  # one host: nothing to measure
        self.subscriptions: list[FakeSubscription] = []
        self.endpoints: dict[str, Callable[[dict], dict]] = {}
        self.sent: dict[str, list[bytes]] = {}  # stream name → encoded messages, in order

    def __enter__(self) -> FakeBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.faults.close()

    def reject(self, reason: str, key: str, error: object) -> None:
        self.counters.add(f"rejected.{reason}")

    # -- the bus's interface ----------------------------------------------------------------------
    def publisher(
        self, stream: Stream[M], *, reliable: bool = True, express: bool | None = None
    ) -> FakePublisher[M]:
        if stream.is_family:
            raise ValueError(f"publish to one member of {stream.name}: stream.at(name)")
        return FakePublisher(self, stream)

    def subscribe(self, stream: Stream[M], handler: Callable[[M], None] | None = None, *,
                  queue_size: int = 1000, trace: bool = True, sporadic: bool = False) -> FakeSubscription[M]:  # fmt: skip
        sub = FakeSubscription(self, stream, handler, queue_size)
        self.subscriptions.append(sub)
        return sub

    def resubscribe_stale(self, now: int) -> int:
        return 0

    def answer(self, verb: str, handler: Callable[[dict], dict]) -> None:
        self.endpoints[verb] = handler

    def ask(self, service: str, verb: str, request: dict | None = None, timeout_s: float = 5.0) -> list[dict]:
        """Only this service's own endpoints answer; a failing handler answers {'error': ...}."""
        if service != self.service or verb not in self.endpoints:
            return []
        try:
            return [self.endpoints[verb](request or {})]
        except Exception as e:
            return [{"error": f"{type(e).__name__}: {e}"}]

    def declare_alive(self) -> None:
        pass

    def watch_alive(self, on_change: Callable[[str, bool, int], None]) -> None:
        pass

    # -- the test's side --------------------------------------------------------------------------
    def inject(self, stream: Stream, msg: Message | bytes) -> None:
        """Deliver a message (or raw payload) on `stream` to every subscription that matches it,
        at the fake clock's now, through the real codec."""
        payload = msg if isinstance(msg, bytes) else encode(msg)
        for sub in [
            s for s in self.subscriptions if s._stream.matches(stream.name) or s.stream == stream.name
        ]:
            sub.deliver(payload, stream.name)

    def published(self, stream: Stream[M]) -> list[M]:
        """What the service published on `stream`, decoded."""
        decode = msgspec.msgpack.Decoder(stream.type).decode
        return [decode(unframe(p)) for p in self.sent.get(stream.name, [])]


def run_steps(service: Any, seconds: float, rate_hz: float | None = None) -> int:
    """Move the service's fake clock on `seconds` in ticks of its loop rate, stepping each tick."""
    clock: FakeClock = service.bus.clock
    dt = 1.0 / (rate_hz or service.loop_rate_hz())
    n = round(seconds / dt)
    for _ in range(n):
        service.step(clock.advance(dt))
    return n
