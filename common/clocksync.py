"""Clock offsets between hosts, NTP-style over each service's `ctl/<service>/clock`, with drift.

Processes on one host share CLOCK_MONOTONIC; across hosts each has its own, apart by their
uptimes and drifting at their crystals' rate errors (tens to hundreds of ppm). For a query sent at
t0 and answered at t3 (our clock) with the remote clock t1 in between, the offset is
t1 − (t0 + t3)/2, and the true offset lies within ± (t3 − t0)/2 of it whatever the path's
asymmetry; the round with the smallest delay wins, as NTP and LSL do (docs/architecture.md, "Time").

`RemoteClock` fits offset(t) = a + b·(t − t_ref) over the recent exchanges (b is the drift) and
states a bound that holds between refreshes: each exchange's ± rtt/2, its distance from the fit,
and the drift's own error times the time since. `OffsetTracker` keeps one per service this
process hears from, refreshed in the background. Only CLOCK_MONOTONIC is used, so a host whose
wall clock is stepped (NTP, by hand) changes nothing here.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

log = logging.getLogger("myolink.clocksync")

# before a drift has been measured (a span of MIN_SPAN_S), the rate error assumed at most: quartz
# is specified to ±20–100 ppm; virtual machines and cheap boards have been seen worse
MAX_DRIFT_PPM = 500.0
MIN_SPAN_NS = 10_000_000_000
DRIFT_FLOOR_PPM = 2.0  # never claim to know the drift better than this

Ask = Callable[..., list[dict]]  # bus.ask(service, verb, timeout_s=...)
Clock = Callable[[], int]


@dataclass(frozen=True)
class Offset:
    offset_ns: int  # remote clock − ours, at at_ns
    rtt_ns: int  # the true offset lies within ± rtt / 2
    at_ns: int = 0  # our clock at the exchange's midpoint


def exchange(ask: Ask, clock: Clock, service: str, rounds: int = 8, timeout_s: float = 1.0) -> Offset | None:
    """The best (smallest round trip) of `rounds` clock queries, or None if nobody answered."""
    best: Offset | None = None
    for _ in range(rounds):
        t0 = clock()
        answers = ask(service, "clock", timeout_s=timeout_s)
        t3 = clock()
        remote = next((a["mono_ns"] for a in answers if "mono_ns" in a), None)
        if remote is None:
            continue
        mid = (t0 + t3) // 2
        sample = Offset(int(remote - mid), t3 - t0, mid)
        if best is None or sample.rtt_ns < best.rtt_ns:
            best = sample
    return best


def measure(bus: Any, service: str, rounds: int = 8, timeout_s: float = 1.0) -> Offset | None:
    """`exchange` through a bus (anything with `ask` and `clock`)."""
    return exchange(bus.ask, bus.clock, service, rounds, timeout_s)


class RemoteClock:
    """One remote clock as seen from here: offset(t) = a + b·(t − t_ref), within ± uncertainty(t)."""

    def __init__(self, window: int = 24) -> None:
        self.samples: collections.deque[Offset] = collections.deque(maxlen=window)
        self._a = 0.0
        self._b = 0.0
        self._t_ref = 0
        self._drift_err = MAX_DRIFT_PPM * 1e-6
        self._anchors: list[tuple[int, float]] = []  # (at_ns, bound there) per sample

    @classmethod
    def same(cls) -> RemoteClock:
        """Our own clock: offset 0, exactly."""
        rc = cls()
        rc._drift_err = 0.0
        rc._anchors = [(0, 0.0)]
        return rc

    def add(self, s: Offset) -> None:
        self.samples.append(s)
        self._fit()

    def _fit(self) -> None:
        ss = list(self.samples)
        t_ref = ss[-1].at_ns
        x = [(s.at_ns - t_ref) / 1e9 for s in ss]  # seconds, ≤ 0
        y = [float(s.offset_ns) for s in ss]
        w = [1.0 / max(s.rtt_ns, 1_000) ** 2 for s in ss]
        span = ss[-1].at_ns - ss[0].at_ns
        if len(ss) >= 3 and span >= MIN_SPAN_NS:
            sw = sum(w)
            xm = sum(wi * xi for wi, xi in zip(w, x, strict=True)) / sw
            ym = sum(wi * yi for wi, yi in zip(w, y, strict=True)) / sw
            sxx = sum(wi * (xi - xm) ** 2 for wi, xi in zip(w, x, strict=True))
            b = sum(wi * (xi - xm) * (yi - ym) for wi, xi, yi in zip(w, x, y, strict=True)) / sxx  # ns/s
            a = ym - b * xm
            resid = [yi - (a + b * xi) for xi, yi in zip(x, y, strict=True)]
            # the slope's standard error, from the residuals (the weights only rank the samples)
            dof = max(len(ss) - 2, 1)
            var = sum(wi * r * r for wi, r in zip(w, resid, strict=True)) / dof / sxx
            drift_err = max(3.0 * math.sqrt(var) * 1e-9, DRIFT_FLOOR_PPM * 1e-6)  # s/s
        else:  # too short to see a drift: assume none, within the worst we allow for
            a, b = y[-1], 0.0
            resid = [yi - a for yi in y]
            drift_err = MAX_DRIFT_PPM * 1e-6
        self._a, self._b, self._t_ref, self._drift_err = a, b, t_ref, drift_err
        # each sample bounds the error at its own time; the bound then grows with the drift's error
        self._anchors = [(s.at_ns, s.rtt_ns / 2 + abs(r)) for s, r in zip(ss, resid, strict=True)]

    @property
    def drift_ppm(self) -> float:
        return self._b / 1e3  # ns per s → ppm

    def offset_at(self, t_ns: int) -> int:
        """Remote clock − ours at our time t_ns."""
        return int(self._a + self._b * (t_ns - self._t_ref) / 1e9)

    def uncertainty_at(self, t_ns: int) -> int:
        """A bound on |offset_at(t) − the true offset| (ns)."""
        return int(min(bound + self._drift_err * abs(t_ns - at) for at, bound in self._anchors))

    def summary(self, now_ns: int) -> dict[str, float]:
        return {"offset_ms": self.offset_at(now_ns) / 1e6, "uncertainty_us": self.uncertainty_at(now_ns) / 1e3,
                "drift_ppm": round(self.drift_ppm, 2), "exchanges": len(self.samples)}  # fmt: skip


class OffsetTracker:
    """Live offsets to the services this process hears from, refreshed in the background.

    `want(service)` asks for one (the bus does when a message's stamp comes from a clock it does
    not know yet); until the first exchange answers, `get` returns None and the caller skips any
    comparison with that clock (and counts it). Refreshed every `period_s` (sooner while the
    drift is still unknown), so the stated bound stays small."""

    def __init__(self, ask: Ask, clock: Clock, own: str, *, period_s: float = 5.0, rounds: int = 4,
                 timeout_s: float = 0.3) -> None:  # fmt: skip
        self._ask, self._clock, self.own = ask, clock, own
        self.period_ns = int(period_s * 1e9)
        self.rounds, self.timeout_s = rounds, timeout_s
        self.clocks: dict[str, RemoteClock] = {own: RemoteClock.same()}  # read by the hot path, no lock
        self.wanted_ns: dict[str, int] = {}
        self.established_ms: dict[str, float] = {}
        self._next_ns: dict[str, int] = {}
        self.failures = 0  # exchanges that raised (logged; the thread goes on)
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def get(self, service: str) -> RemoteClock | None:
        return self.clocks.get(service)

    def want(self, service: str) -> None:
        if service in self.wanted_ns or service in self.clocks:
            return
        with self._lock:
            self.wanted_ns.setdefault(service, self._clock())
            if self._thread is None and not self._stop.is_set():
                self._thread = threading.Thread(target=self._run, name="clock-offsets", daemon=True)
                self._thread.start()
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            now = self._clock()
            for service in list(self.wanted_ns):
                if now < self._next_ns.get(service, 0) or self._stop.is_set():
                    continue
                try:
                    self._refresh(service)
                except Exception as e:  # one bad exchange must not end this process's clock sync
                    self.failures += 1
                    self._next_ns[service] = now + 500_000_000
                    log.warning("clock exchange with %s failed: %r", service, e)
            self._wake.wait(0.25)
            self._wake.clear()

    def _refresh(self, service: str) -> None:
        found = exchange(self._ask, self._clock, service, self.rounds, self.timeout_s)
        now = self._clock()
        if found is None:  # not answering (yet): try again soon
            self._next_ns[service] = now + 500_000_000
            return
        rc = self.clocks.get(service) or RemoteClock()
        rc.add(found)
        if service not in self.clocks:
            self.clocks[service] = rc
            self.established_ms[service] = (now - self.wanted_ns[service]) / 1e6
        young = rc.samples[-1].at_ns - rc.samples[0].at_ns < MIN_SPAN_NS
        self._next_ns[service] = now + (self.period_ns // 3 if young else self.period_ns)

    def snapshot(self, now_ns: int) -> dict[str, dict[str, float]]:
        """Per remote service: offset, bound, drift, and how long it took to establish."""
        return {s: {**rc.summary(now_ns), "established_ms": self.established_ms.get(s, 0.0)}
                for s, rc in list(self.clocks.items()) if s != self.own}  # fmt: skip
