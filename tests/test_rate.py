from __future__ import annotations

import threading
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


def test_an_overrun_from_the_steps_own_work_is_told_apart_from_a_late_wake():
    loop = RateLoop(200.0)  # 5 ms
    loop.sleep()
    time.sleep(0.012)  # the work itself is longer than a period
    loop.sleep()
    assert loop.overruns == 1 and loop.overruns_work == 1
    assert loop.work_us(100)[0] >= 12_000
    # a short step after a wake that came too late: an overrun, but not the work's fault
    time.sleep(max(0.0, (loop.next_deadline_ns - time.monotonic_ns()) / 1e9) + 0.001)
    loop._woke_ns = time.monotonic_ns()  # as if the OS handed the loop the CPU only now
    loop.sleep()
    assert loop.overruns == 2 and loop.overruns_work == 1


def test_an_anchored_loop_puts_its_deadlines_on_the_anchor_grid_within_a_period():
    now = time.monotonic_ns()
    for anchor in (now + 3_700_000, now - 12_345_678):  # ahead of the start, and behind it
        loop = RateLoop(200.0, anchor_ns=anchor)  # 5 ms
        assert (loop.next_deadline_ns - anchor) % loop.period_ns == 0
        assert 0 < loop.next_deadline_ns - time.monotonic_ns() <= loop.period_ns
        loop.sleep()
        assert loop.overruns == 0


def test_a_wake_event_ends_the_sleep_early_without_moving_the_schedule():
    loop = RateLoop(50.0)  # 20 ms
    loop.sleep()
    wake = threading.Event()
    threading.Timer(0.004, wake.set).start()
    t0 = time.monotonic_ns()
    deadline = loop.next_deadline_ns
    assert loop.sleep(wake) == 0
    assert time.monotonic_ns() < deadline, "woken by the event, well before the tick"
    assert time.monotonic_ns() - t0 >= 3_000_000 and not wake.is_set()
    assert loop.early_wakes == 1 and loop.tick == 1 and loop.next_deadline_ns == deadline
    loop.sleep(wake)  # nothing set: sleeps to the tick
    assert time.monotonic_ns() >= deadline and loop.tick == 2 and loop.overruns == 0


def test_an_input_set_just_before_the_tick_is_left_to_the_tick():
    loop = RateLoop(50.0)  # 20 ms
    loop.sleep()
    wake = threading.Event()
    deadline = loop.next_deadline_ns
    threading.Timer(max(deadline - time.monotonic_ns() - 100_000, 0) / 1e9, wake.set).start()
    loop.sleep(wake)  # set 0.1 ms before the tick, inside WAKE_MARGIN_NS
    assert time.monotonic_ns() >= deadline
    assert loop.early_wakes == 0 and loop.tick == 2 and not wake.is_set()


def test_up_measures_its_loop_floor_at_the_robots_own_tick_rate_and_hints():
    from common.supervisor import _robot_loop

    assert _robot_loop({}) == (500.0, 0.0, 0.0)  # 1 kHz physics, two steps a tick
    assert _robot_loop({"robot": {"steps_per_wake": 4, "slice_us": 100.0}}) == (250.0, 100.0, 0.0)
