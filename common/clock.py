"""The one clock of myolink: CLOCK_MONOTONIC in nanoseconds.

Processes on one host share it, so a stamp taken in acquisition can be subtracted from one taken
in the robot. Across hosts each has its own, and a stamp is compared with another host's clock
only through a measured offset (common/clocksync.py, docs/architecture.md, "Time"). Wall time is
only used to label recordings for viewers.

Test fault: `MYOLINK_TEST_CLOCK_RATE_PPM` in a process's environment makes its clock run that
many parts per million fast (negative: slow), the way a real host's crystal drifts; a time
namespace (`unshare --time --monotonic S`) gives it another host's offset.
"""

from __future__ import annotations

import os
import time

RATE_ERROR_ENV = "MYOLINK_TEST_CLOCK_RATE_PPM"
_rate_ppm = float(os.environ.get(RATE_ERROR_ENV) or 0.0)

if _rate_ppm:
    _t0 = time.monotonic_ns()
    _rate = _rate_ppm * 1e-6

    def now_ns() -> int:
        t = time.monotonic_ns()
        return t + int((t - _t0) * _rate)
else:
    now_ns = time.monotonic_ns


def wall_minus_monotonic_ns() -> int:
    """Offset that turns a monotonic stamp into Unix time (for MCAP viewers)."""
    return time.time_ns() - now_ns()
