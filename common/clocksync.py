"""Clock offsets between hosts, NTP-style over each service's `ctl/<service>/clock` queryable.

Processes on one host share CLOCK_MONOTONIC; across hosts each has its own. For a query sent at
t0 and answered at t3 (our clock) with the service's clock t1 in between, the offset is
t1 − (t0 + t3)/2, known to within ± (t3 − t0)/2; the round with the smallest delay wins, as
LSL does (docs/architecture.md, "Time"). The recorder measures every service it sees and records the result on
`clock/offsets`, and `myolink latency` maps every stamp to the recorder's clock with it.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.bus import Bus
from common.clock import now_ns


@dataclass(frozen=True)
class Offset:
    offset_ns: int
    rtt_ns: int


def measure(bus: Bus, service: str, rounds: int = 8, timeout_s: float = 1.0) -> Offset | None:
    best: Offset | None = None
    for _ in range(rounds):
        t0 = now_ns()
        answers = bus.ask(service, "clock", timeout_s=timeout_s)
        t3 = now_ns()
        remote = next((a["mono_ns"] for a in answers if "mono_ns" in a), None)
        if remote is None:
            continue
        sample = Offset(int(remote - (t0 + t3) / 2), t3 - t0)
        if best is None or sample.rtt_ns < best.rtt_ns:
            best = sample
    return best
