"""A fixed-rate loop that keeps to an absolute schedule and counts overruns."""

from __future__ import annotations

import threading
import time

import numpy as np

from common.clock import now_ns

RECENT_TICKS = 4096  # the window the work-time percentiles are taken over
# an input that arrives nearer its tick than this is taken by the tick: an early step that ran
# on past the deadline would make the tick late (an overrun) for a gain of under this much
WAKE_MARGIN_NS = 250_000


class RateLoop:
    """Deadlines are start + k·period, so small sleep errors never accumulate into drift.

    When a step runs past the next deadline the missed ticks are skipped (no burst of catch-up
    steps) and counted as overruns; sources that must emit an exact sample count compute it from
    elapsed time instead of counting ticks.

    An overrun has two possible causes, and they need different fixes: the step's own work took
    longer than a period (`overruns_work`: make the step cheaper), or the OS woke the loop so late
    that the rest of the period was too short (the remainder: a loaded machine, or a priority).
    The work time of the last RECENT_TICKS steps is kept for its percentiles.

    A loop whose inputs must not wait for its tick passes `sleep` an event its input callbacks
    set: the caller then steps at once, between ticks, and the schedule stays as it was
    (`early_wakes` counts these steps; the ticks and overruns are the schedule's alone).
    """

    def __init__(self, rate_hz: float, anchor_ns: int | None = None) -> None:
        """`anchor_ns`: a time the deadlines must fall on (mod one period), e.g. when a source's
        next block is due, so a tick never waits most of a period for data that is already there;
        None: the deadlines fall where the loop starts."""
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.period_ns = round(1e9 / rate_hz)
        now = now_ns()
        # the latest deadline of the anchor's grid not after now: the first tick is within a period
        self.start_ns = now if anchor_ns is None else now - (now - anchor_ns) % self.period_ns
        self.tick = 0
        self.overruns = 0
        self.overruns_work = 0
        self.early_wakes = 0
        self.late_ns_max = 0
        self._jitter_sum_ns = 0
        self._woke_ns = now
        self._work_ns = np.zeros(RECENT_TICKS, np.int64)
        self._n_work = 0

    @property
    def next_deadline_ns(self) -> int:
        return self.start_ns + (self.tick + 1) * self.period_ns

    def sleep(self, wake: threading.Event | None = None) -> int:
        """Wait for the next deadline, or until `wake` is set more than WAKE_MARGIN_NS before it
        (then return 0 at once, the tick still to come); return the ticks skipped (0 when on
        time). `wake` is cleared before the caller steps: an input set after that wakes the next
        call."""
        deadline = self.next_deadline_ns
        now = now_ns()
        work = now - self._woke_ns
        self._work_ns[self._n_work % RECENT_TICKS] = work
        self._n_work += 1
        skipped = 0
        if now > deadline:
            skipped = (now - deadline) // self.period_ns
            self.overruns += 1
            if work > self.period_ns:
                self.overruns_work += 1
            self.tick += skipped
            deadline = self.next_deadline_ns
        elif wake is None:
            time.sleep((deadline - now) / 1e9)
        else:
            if wake.wait((deadline - now) / 1e9):
                left = deadline - now_ns()
                if left > WAKE_MARGIN_NS:
                    wake.clear()
                    self.early_wakes += 1
                    self._woke_ns = now_ns()
                    return 0
                if left > 0:
                    time.sleep(left / 1e9)
            wake.clear()
        self._woke_ns = now_ns()
        late = self._woke_ns - deadline
        if late > 0:
            self.late_ns_max = max(self.late_ns_max, late)
            self._jitter_sum_ns += late
        self.tick += 1
        return skipped

    def mean_late_us(self) -> float:
        return self._jitter_sum_ns / max(self.tick, 1) / 1e3

    def work_us(self, *q: float) -> list[float]:
        """Percentiles q (0–100) of the step's own work time over the recent ticks, µs."""
        n = min(self._n_work, RECENT_TICKS)
        if not n:
            return [0.0] * len(q)
        return [float(v) / 1e3 for v in np.percentile(self._work_ns[:n], q)]
