"""`myolink bench loop`: how well this machine keeps a fixed-rate loop, with nothing else of ours.

The robot's overrun rate mixes two things: what our step costs and how late the OS (and, on a
virtual machine, the hypervisor) wakes the loop. This bench runs our RateLoop with a fixed
busy-wait as the "work", so its overrun rate is the floor any service loop at that rate will
see on this machine, at the chosen priority.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from common.rate import RateLoop
from common.sched import set_loop_sched
from common.stats import summary


def _spin(us: float) -> None:
    end = time.perf_counter_ns() + int(us * 1e3)
    while time.perf_counter_ns() < end:
        pass


def run_loop_bench(rate_hz: float = 1000.0, work_us: float = 100.0, seconds: float = 10.0,
                   realtime_priority: int = 0, slice_us: float = 0.0,
                   timer_slack_us: float = 0.0) -> dict:  # fmt: skip
    """On a thread of its own, with the scheduling a service loop would ask for (the robot's
    `realtime_priority`, `slice_us`, `timer_slack_us`), so the floor is that of such a loop and
    the caller's own thread keeps its settings."""
    result: dict = {}
    errors: list[BaseException] = []

    def run() -> None:
        try:
            result.update(_bench(rate_hz, work_us, seconds, realtime_priority, slice_us, timer_slack_us))
        except BaseException as e:  # SystemExit included: raised again on the caller's thread
            errors.append(e)

    t = threading.Thread(target=run, name="bench-loop")
    t.start()
    t.join()
    if errors:
        raise errors[0]
    return result


def _bench(rate_hz: float, work_us: float, seconds: float, realtime_priority: int, slice_us: float,
           timer_slack_us: float) -> dict:  # fmt: skip
    log = logging.getLogger("myolink.bench")
    if not set_loop_sched(realtime_priority, slice_us, timer_slack_us, log, calling_thread_only=True):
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
        "slice_us": slice_us,
        "timer_slack_us": timer_slack_us,
        "ticks": ticks,
        "overruns": loop.overruns,
        "overrun_rate": round(loop.overruns / max(ticks, 1), 4),
        "wake_late": summary(late, "us"),
    }
