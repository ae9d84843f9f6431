"""Health counters shared by the bus and the service loop, and burst-limited logging."""

from __future__ import annotations

import logging
import threading
import time
from collections import defaultdict


class Counters:
    """Named counters updated from zenoh's threads and read by the service loop.

    No lock: `d[str] += n` runs without a Python-level call, so CPython 3.11+ cannot switch
    threads inside it; a lock here measurably lengthened the 1 kHz hot path (~9 µs cold).
    """

    def __init__(self) -> None:
        self.values: dict[str, int] = defaultdict(int)  # hot paths increment this directly

    def add(self, name: str, n: int = 1) -> None:
        self.values[name] += n

    def get(self, name: str) -> int:
        return self.values.get(name, 0)

    def snapshot(self) -> dict[str, int]:
        return dict(self.values)


class BurstLog:
    """Log the first event of a burst, then at most one summary line per `interval_s`.

    A fuzzer sending 10 000 bad payloads must not produce 10 000 log lines.
    """

    def __init__(self, logger: logging.Logger, interval_s: float = 1.0) -> None:
        self._logger = logger
        self._interval_s = interval_s
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = defaultdict(int)

    def warning(self, topic: str, message: str) -> None:
        now = time.monotonic()
        with self._lock:
            last = self._last.get(topic)
            if last is not None and now - last < self._interval_s:
                self._suppressed[topic] += 1
                return
            self._last[topic] = now
            suppressed = self._suppressed.pop(topic, 0)
        more = f" ({suppressed} more since the last report)" if suppressed else ""
        self._logger.warning("%s%s", message, more)
