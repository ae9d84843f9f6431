"""`myolink bench loop`: how well this machine keeps a fixed-rate loop, with nothing else of ours.

The robot's overrun rate mixes two things: what our step costs and how late the OS (and, on a
virtual machine, the hypervisor) wakes the loop. This bench runs our RateLoop with a fixed
busy-wait as the "work", so its overrun rate is the floor any service loop at that rate will
see on this machine, at the chosen priority.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from common.rate import RateLoop
from common.stats import summary


def _spin(us: float) -> None:
    end = time.perf_counter_ns() + int(us * 1e3)
    while time.perf_counter_ns() < end:
        pass


def run_loop_bench(rate_hz: float = 1000.0, work_us: float = 100.0, seconds: float = 10.0,
                   realtime_priority: int = 0) -> dict:  # fmt: skip
    if realtime_priority > 0:
        from common.service import set_realtime

        if not set_realtime(realtime_priority, logging.getLogger("myolink.bench")):
            raise SystemExit("realtime priority refused (needs root or CAP_SYS_NICE)")
    loop = RateLoop(rate_hz)
    late_us = []
    end_ns = loop.start_ns + int(seconds * 1e9)
    while loop.next_deadline_ns < end_ns:
        _spin(work_us)
        deadline = loop.next_deadline_ns
        loop.sleep()
        late_us.append(max(time.monotonic_ns() - deadline, 0) / 1e3)
    ticks = loop.tick
    late = np.asarray(late_us)
    return {
        "rate_hz": rate_hz,
        "work_us": work_us,
        "seconds": seconds,
        "realtime_priority": realtime_priority,
        "ticks": ticks,
        "overruns": loop.overruns,
        "overrun_rate": round(loop.overruns / max(ticks, 1), 4),
        "wake_late": summary(late, "us"),
    }
