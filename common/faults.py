"""Seeded fault injection on the sending side of the bus (docs/architecture.md, "Testing"), per stream.

A `FaultSpec` names a stream pattern and what goes wrong on it: messages dropped (at a rate, in
bursts), delayed (fixed + uniform jitter, which also reorders), duplicated, held back and sent
after the next one (reorder), corrupted (one byte flipped: the CRC catches it at the receiver),
or a frozen publisher (nothing leaves). Specs come from `[bus] faults` (a scenario file, or
`myolink up --fault STREAM:key=value,...`) and can be replaced at run time over
`ctl/<service>/faults`. Every fault is counted in the service's health under `faults.*`.

Injected on the publisher, so a fault is a property of the link out of one service, and the
header's send stamp is taken before it: an injected delay shows as transport time.
"""

from __future__ import annotations

import fnmatch
import heapq
import random
import threading
import time
from collections.abc import Callable

import msgspec

from common.health import Counters

Send = Callable[[bytes], None]


class FaultSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    stream: str  # glob over stream names ("hand/intent", "sensors/*"; '*' may span '/')
    drop: float = 0.0  # probability that a message starts a loss burst
    burst: int = 1  # messages lost per burst
    delay_ms: float = 0.0
    jitter_ms: float = 0.0  # uniform in ±jitter around delay_ms (never below 0)
    duplicate: float = 0.0
    reorder: float = 0.0  # probability a message is held back and sent after the next one
    corrupt: float = 0.0  # probability that one byte is flipped
    freeze: bool = False  # nothing leaves: a publisher that hangs

    def validate(self) -> FaultSpec:
        for name in ("drop", "duplicate", "reorder", "corrupt"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"fault {self.stream}: {name} must be a probability in [0, 1], got {v}")
        if self.burst < 1 or self.delay_ms < 0 or self.jitter_ms < 0:
            raise ValueError(f"fault {self.stream}: burst ≥ 1, delay_ms ≥ 0 and jitter_ms ≥ 0")
        return self


def parse_fault(text: str) -> FaultSpec:
    """`hand/intent:delay_ms=50,jitter_ms=20` → FaultSpec (the `--fault` flag)."""
    stream, _, rest = text.partition(":")
    fields: dict = {"stream": stream.strip()}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, _, value = item.partition("=")
        if key == "freeze":
            fields[key] = value.lower() in ("", "1", "true", "yes")
        else:
            fields[key] = int(value) if key == "burst" else float(value)
    try:
        return msgspec.convert(fields, FaultSpec).validate()
    except msgspec.ValidationError as e:
        raise ValueError(f"--fault {text!r}: {e}") from None


class _Link:
    """The faults of one publisher's stream; keeps its own loss burst and held-back message."""

    def __init__(self, spec: FaultSpec, injector: FaultInjector) -> None:
        self.spec = spec
        self._inj = injector
        self._burst_left = 0
        self._held: bytes | None = None

    def send(self, payload: bytes, put: Send) -> None:
        s, inj, rng = self.spec, self._inj, self._inj.rng
        count = inj.counters.add
        if s.freeze:
            count("faults.frozen")
            return
        if self._burst_left or (s.drop and rng.random() < s.drop):
            self._burst_left = (self._burst_left or s.burst) - 1
            count("faults.dropped")
            return
        if s.corrupt and rng.random() < s.corrupt and payload:
            damaged = bytearray(payload)
            damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
            payload = bytes(damaged)
            count("faults.corrupted")
        copies = 2 if s.duplicate and rng.random() < s.duplicate else 1
        if copies == 2:
            count("faults.duplicated")
        if s.reorder and self._held is None and rng.random() < s.reorder:
            self._held = payload  # goes out right after the next one
            count("faults.reordered")
            return
        out = [payload] * copies
        if self._held is not None:
            out.append(self._held)
            self._held = None
        delay = s.delay_ms + (rng.uniform(-s.jitter_ms, s.jitter_ms) if s.jitter_ms else 0.0)
        for p in out:
            if delay > 0:
                count("faults.delayed")
                inj.later(max(delay, 0.0) / 1e3, p, put)
            else:
                put(p)


class FaultInjector:
    def __init__(self, specs: list[FaultSpec], counters: Counters, seed: int = 0) -> None:
        self.counters = counters
        self.rng = random.Random(seed)
        self._lock = threading.Lock()
        self._heap: list[tuple[float, int, bytes, Send]] = []
        self._n = 0
        self._wake = threading.Condition(self._lock)
        self._closed = False
        self._thread: threading.Thread | None = None
        self.set(specs)

    @property
    def active(self) -> bool:
        return bool(self._specs)

    def set(self, specs: list[FaultSpec]) -> None:
        """Replace the faults (run time: ctl/<service>/faults); links are rebuilt on next use."""
        self._specs = [s.validate() for s in specs]
        self._links: dict[str, _Link | None] = {}

    def specs(self) -> list[FaultSpec]:
        return list(self._specs)

    def link(self, stream: str) -> _Link | None:
        try:
            return self._links[stream]
        except KeyError:
            spec = next((s for s in self._specs if fnmatch.fnmatchcase(stream, s.stream)), None)
            link = self._links[stream] = _Link(spec, self) if spec else None
            return link

    def later(self, delay_s: float, payload: bytes, put: Send) -> None:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="fault-delays", daemon=True)
                self._thread.start()
            self._n += 1
            heapq.heappush(self._heap, (time.monotonic() + delay_s, self._n, payload, put))
            self._wake.notify()

    def _run(self) -> None:
        with self._lock:
            while not self._closed:
                if not self._heap:
                    self._wake.wait()
                    continue
                due = self._heap[0][0] - time.monotonic()
                if due > 0:
                    self._wake.wait(due)
                    continue
                _, _, payload, put = heapq.heappop(self._heap)
                self._lock.release()
                try:
                    put(payload)
                except Exception:  # the session may be closing
                    self.counters.add("faults.send_errors")
                finally:
                    self._lock.acquire()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._wake.notify()
