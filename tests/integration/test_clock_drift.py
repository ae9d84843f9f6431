"""A service whose clock drifts (200 ppm fast, a test-only clock fault) over 30 s: the live offset
this process keeps to it is, at every check, within the uncertainty it states."""

from __future__ import annotations

import json
import time

import pytest

from common.clock import RATE_ERROR_ENV
from common.clocksync import measure
from tests.procs import alive_set, stop, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_offsets_to_a_drifting_clock_stay_within_their_uncertainty_over_30_s(hub, tmp_path):
    alive = alive_set(hub)
    proc = hub.spawn(
        "loadgen", "loadgen.rate_hz=50", log=tmp_path / "loadgen.log", env={RATE_ERROR_ENV: "200"}
    )
    wait_until(lambda: "loadgen" in alive, 20, "loadgen alive")
    tracker = hub.bus.clocks
    t_want = time.monotonic()
    tracker.want("loadgen")
    wait_until(lambda: tracker.get("loadgen") is not None, 10, "an offset to loadgen")
    checks = []
    end = time.monotonic() + 30.0
    while time.monotonic() < end:
        time.sleep(1.0)
        fresh = measure(hub.bus, "loadgen", rounds=6, timeout_s=0.5)  # an independent exchange
        if fresh is None:
            continue
        est = tracker.get("loadgen")
        err = abs(est.offset_at(fresh.at_ns) - fresh.offset_ns)
        allowed = est.uncertainty_at(fresh.at_ns) + fresh.rtt_ns / 2
        checks.append({"t_s": round(time.monotonic() - t_want, 1), "err_us": err / 1e3,
                       "allowed_us": allowed / 1e3, "drift_ppm": round(est.drift_ppm, 1)})  # fmt: skip
    assert stop(proc) == 0
    est = tracker.get("loadgen")
    report = {"established_ms": tracker.established_ms["loadgen"], "drift_ppm": est.drift_ppm,
              "worst_err_over_allowed": max(c["err_us"] / c["allowed_us"] for c in checks),
              "offset_moved_ms": (checks[-1]["t_s"] - checks[0]["t_s"]) * 200e-6 * 1e3, "checks": len(checks)}  # fmt: skip
    print("\ndrifting clock:", json.dumps(report))
    assert len(checks) >= 20
    bad = [c for c in checks if c["err_us"] > c["allowed_us"]]
    assert not bad, bad
    assert 150 < est.drift_ppm < 250, est.drift_ppm
