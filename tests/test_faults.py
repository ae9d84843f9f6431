"""The fault injector alone: each fault does what it says, seeded, and is counted."""

from __future__ import annotations

import time

import pytest

from common.faults import FaultInjector, FaultSpec, parse_fault
from common.health import Counters
from common.messages import CorruptFrame, frame, unframe


def run(spec: FaultSpec, n: int = 2000, seed: int = 1) -> tuple[list[bytes], Counters]:
    counters = Counters()
    inj = FaultInjector([spec], counters, seed=seed)
    out: list[bytes] = []
    link = inj.link("hand/intent")
    for i in range(n):
        link.send(frame(i.to_bytes(4, "little")), out.append)
    deadline = time.monotonic() + 5
    while spec.delay_ms and len(out) < n * (1 - spec.drop * spec.burst) * 0.9 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(spec.delay_ms / 1e3 + spec.jitter_ms / 1e3 + 0.05)
    inj.close()
    return out, counters


def seqs(out: list[bytes]) -> list[int]:
    return [int.from_bytes(unframe(p), "little") for p in out]


def test_only_matching_streams_get_faults():
    inj = FaultInjector([FaultSpec(stream="sensors/*", drop=1.0)], Counters())
    assert inj.link("sensors/imu/hand") is not None and inj.link("hand/intent") is None


def test_drop_rate_and_bursts():
    out, c = run(FaultSpec(stream="hand/*", drop=0.1, burst=3))
    lost = 2000 - len(out)
    assert c.values["faults.dropped"] == lost
    assert 0.2 * 2000 < lost < 0.32 * 2000  # a burst of 3 starts at ~10 % of the messages left
    gaps = [b - a - 1 for a, b in zip(seqs(out), seqs(out)[1:], strict=False) if b - a > 1]
    assert set(gaps) <= {3, 6, 9}  # bursts, back to back at most


def test_delay_with_jitter_delays_and_reorders():
    counters = Counters()
    inj = FaultInjector([FaultSpec(stream="hand/intent", delay_ms=30, jitter_ms=20)], counters, seed=3)
    arrivals: list[tuple[float, int]] = []
    sent: dict[int, float] = {}
    link = inj.link("hand/intent")
    for i in range(200):
        sent[i] = time.monotonic()
        link.send(frame(i.to_bytes(4, "little")), lambda p: arrivals.append((time.monotonic(), p)))
        time.sleep(0.001)
    time.sleep(0.2)
    inj.close()
    delays = [(t - sent[int.from_bytes(unframe(p), "little")]) * 1e3 for t, p in arrivals]
    assert len(delays) == 200 and min(delays) >= 9.0 and max(delays) <= 60.0
    order = [int.from_bytes(unframe(p), "little") for _, p in arrivals]
    assert order != sorted(order)  # jitter wider than the send interval reorders


def test_duplicate_reorder_corrupt_freeze_are_counted():
    out, c = run(FaultSpec(stream="hand/intent", duplicate=0.05))
    assert len(out) == 2000 + c.values["faults.duplicated"] and c.values["faults.duplicated"] > 50
    out, c = run(FaultSpec(stream="hand/intent", reorder=0.05))
    assert sorted(seqs(out)) == list(range(2000)) and seqs(out) != list(range(2000))
    out, c = run(FaultSpec(stream="hand/intent", corrupt=0.01))
    bad = 0
    for p in out:
        try:
            unframe(p)
        except CorruptFrame:
            bad += 1
    assert bad == c.values["faults.corrupted"] > 5  # the CRC catches every flipped bit
    out, c = run(FaultSpec(stream="hand/intent", freeze=True))
    assert out == [] and c.values["faults.frozen"] == 2000


def test_seeded_runs_repeat():
    a, _ = run(FaultSpec(stream="hand/intent", drop=0.2), seed=5)
    b, _ = run(FaultSpec(stream="hand/intent", drop=0.2), seed=5)
    assert a == b


def test_parse_fault_flag():
    spec = parse_fault("hand/intent:delay_ms=50,jitter_ms=20,burst=2,drop=0.1")
    assert (spec.stream, spec.delay_ms, spec.jitter_ms, spec.burst, spec.drop) == (
        "hand/intent",
        50,
        20,
        2,
        0.1,
    )
    assert parse_fault("arm/joint_target:freeze").freeze
    with pytest.raises(ValueError):
        parse_fault("x:drop=2")
