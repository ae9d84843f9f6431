from __future__ import annotations

import time

from common.rate import RateLoop


def test_a_slow_step_is_counted_as_an_overrun_and_missed_ticks_are_skipped():
    loop = RateLoop(200.0)  # 5 ms
    loop.sleep()
    time.sleep(0.030)  # a step that takes six periods
    skipped = loop.sleep()
    assert loop.overruns == 1
    assert skipped >= 4


def test_schedule_is_absolute_so_ticks_track_elapsed_time():
    loop = RateLoop(500.0)
    for _ in range(100):
        loop.sleep()
    # deadlines are start + k·period: the tick count is what elapsed time allows, never more
    elapsed_ticks = (time.monotonic_ns() - loop.start_ns) // loop.period_ns
    assert loop.tick <= elapsed_ticks + 1
