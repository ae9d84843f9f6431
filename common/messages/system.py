"""Service health and the transport benchmark's probe."""

from __future__ import annotations

from common.messages.base import Message
from common.messages.header import NDArray


class Health(Message):
    """Counters of one service, published on `health/<service>` about twice a second."""

    service: str
    status: str  # "ok" | "degraded" | "stopping"
    uptime_s: float = 0.0
    counters: dict[str, int] = {}  # received, published, rejected, late, overruns, dropped_queue, ...
    gauges: dict[str, float] = {}  # achieved rates, jitter, queue depth
    notes: list[str] = []


class Probe(Message):
    """Payload of the transport benchmark and of synthetic load tests."""

    payload: NDArray


class ClockOffsets(Message):
    """NTP-style clock offsets of services as seen by `reference` (the recorder): a service's
    CLOCK_MONOTONIC minus the reference's, from the round trip with the smallest delay."""

    reference: str
    offset_ns: dict[str, int] = {}  # at the message's stamp
    rtt_ns: dict[str, int] = {}  # the best exchange's round trip
    uncertainty_ns: dict[str, int] = {}  # a bound on the offset's error at the stamp (drift included)
    drift_ppm: dict[str, float] = {}  # the service's clock rate against the reference's


class LogRecord(Message):
    """One log line of a service, on `log/<service>` (INFO and above), for viewers and recordings."""

    service: str
    level: str  # DEBUG, INFO, WARNING, ERROR, CRITICAL
    message: str
    logger: str = ""
    file: str = ""
    line: int = 0
