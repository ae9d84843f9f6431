"""Clock offsets: measured over a real queryable, and applied by the latency report."""

from __future__ import annotations

import msgspec

from common import keys, streams
from common.clocksync import Offset, RemoteClock, measure
from common.latency import analyse
from common.mcap_io import McapWriter
from common.messages import ClockOffsets, HandIntent, Header, Hop, Origin
from tests.procs import alive_set, stop, wait_until


def test_offset_between_processes_of_one_host_is_zero_within_its_bound(hub, tmp_path):
    alive = alive_set(hub)
    proc = hub.spawn("loadgen", log=tmp_path / "loadgen.log")
    wait_until(lambda: "loadgen" in alive, 20, "loadgen alive")
    found = measure(hub.bus, "loadgen", rounds=8)
    assert found is not None and 0 < found.rtt_ns < 50_000_000
    assert abs(found.offset_ns) <= found.rtt_ns / 2  # one CLOCK_MONOTONIC: the true offset is 0
    assert measure(hub.bus, "nobody", rounds=2, timeout_s=0.2) is None
    assert stop(proc) == 0


def test_latency_report_maps_each_hosts_stamps_to_the_recorders_clock(tmp_path):
    """acquisition's clock runs 5 ms behind the recorder's, hand_tracker's 20 ms ahead."""
    ms = 1_000_000
    off = {"acquisition": -5 * ms, "hand_tracker": 20 * ms}
    w = McapWriter(tmp_path / "r.mcap")
    offsets = ClockOffsets(reference="recorder", offset_ns=off, rtt_ns={k: ms for k in off})
    w.write(keys.key("r", streams.CLOCK_OFFSETS.name), "ClockOffsets", msgspec.json.encode(offsets), 1, 1, 0)
    for i in range(20):
        t = (100 + i * 10) * ms  # recorder clock: measured at t, 2 ms to the tracker, 1 ms inside, 3 ms on
        h = Header(seq=i, stamp_ns=t + off["acquisition"],
                   origin=[Origin(streams.EMG.name, i, t + off["acquisition"])],
                   hops=[Hop("acquisition", t + off["acquisition"], t + off["acquisition"]),
                         Hop("hand_tracker", t + 2 * ms + off["hand_tracker"], t + 3 * ms + off["hand_tracker"])])  # fmt: skip
        msg = HandIntent(header=h, gesture="power", force_n=1.0)
        w.write(
            keys.key("r", streams.HAND_INTENT.name),
            "HandIntent",
            msgspec.json.encode(msg),
            t + 6 * ms,
            h.stamp_ns,
            i,
        )
    w.close()
    result = analyse(tmp_path / "r.mcap")
    stream = result["streams"][streams.HAND_INTENT.name]
    assert abs(stream["end_to_end_ms"]["p50"] - 6.0) < 1e-6
    assert abs(stream["hops"][1]["transport_ms"]["p50"] - 2.0) < 1e-6
    assert abs(stream["to_recorder_ms"]["p50"] - 3.0) < 1e-6
    assert "NTP-style" in result["clock"]


def test_a_drifting_remote_clock_stays_within_its_stated_bound_between_refreshes():
    """200 ppm fast and an hour apart, exchanged every 5 s with 0.2–2 ms round trips (one
    asymmetric): at every ms between exchanges the estimate is within its bound, and the fit
    finds the drift."""
    import random

    rng = random.Random(3)
    rate, base = 200e-6, 3_600_000_000_000

    def true_offset(t: int) -> float:
        return base + rate * t

    rc = RemoteClock()
    worst = 0.0
    t = 1_000_000_000
    for k in range(13):  # 60 s
        rtt = rng.randint(200_000, 2_000_000)
        asym = rng.uniform(-0.5, 0.5) * rtt  # the path's asymmetry moves the sample within ± rtt/2
        rc.add(Offset(int(true_offset(t) + asym), rtt, t))
        for dt in range(0, 5_000_000_000, 50_000_000):
            now = t + dt
            err = abs(rc.offset_at(now) - true_offset(now))
            assert err <= rc.uncertainty_at(now), (k, dt, err, rc.uncertainty_at(now))
            worst = max(worst, err)
        t += 5_000_000_000
    assert abs(rc.drift_ppm - 200.0) < 20.0, rc.drift_ppm
    assert rc.uncertainty_at(t) < 2_000_000  # a bound that still means something: < 2 ms


def test_without_a_drift_yet_the_bound_assumes_the_worst_rate():
    rc = RemoteClock()
    rc.add(Offset(5_000, 1_000, 0))
    assert rc.uncertainty_at(0) == 500
    assert rc.uncertainty_at(1_000_000_000) == 500 + 500_000  # 1 s at 500 ppm


def test_a_reply_that_is_not_ours_becomes_an_error_not_an_exception():
    from common.bus import reply_dict

    assert reply_dict(b'{"mono_ns": 5}', ok=True) == {"mono_ns": 5}
    assert reply_dict(b"", ok=False) == {"error": "an error reply without a message"}
    assert reply_dict(b"Timeout", ok=False) == {"error": "Timeout"}
    assert reply_dict(b"[1, 2]", ok=True) == {"error": "[1, 2]"}
    assert reply_dict(b"\xff\xfe", ok=False)["error"]


def test_the_clock_sync_thread_outlives_an_exchange_that_raises():
    import time

    from common.clocksync import OffsetTracker

    calls = []

    def ask(service, verb, timeout_s=0.3):
        calls.append(service)
        if len(calls) == 1:
            raise ValueError("a reply nobody could decode")
        return [{"mono_ns": time.monotonic_ns()}]

    tracker = OffsetTracker(ask, time.monotonic_ns, own="me", rounds=1)
    tracker.want("other")
    deadline = time.monotonic() + 5
    while tracker.get("other") is None and time.monotonic() < deadline:
        time.sleep(0.05)
    tracker.stop()
    assert tracker.failures == 1 and tracker.get("other") is not None
