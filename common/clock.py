"""The one clock of myolink: CLOCK_MONOTONIC in nanoseconds.

Processes on one host share it, so a stamp taken in acquisition can be subtracted from one taken in
the robot. Across hosts an offset must be estimated (docs/architecture.md, "Time"); latency reports say which clock
each figure used. Wall time is only used to label recordings for viewers.
"""

from __future__ import annotations

import time

now_ns = time.monotonic_ns


def wall_minus_monotonic_ns() -> int:
    """Offset that turns a monotonic stamp into Unix time (for MCAP viewers)."""
    return time.time_ns() - time.monotonic_ns()
