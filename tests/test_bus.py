"""The bus over real zenoh sessions (two sessions in this process, joined on loopback)."""

from __future__ import annotations

import random
import time

import msgspec
import numpy as np
import pytest
import zenoh

from common import keys, streams
from common.bus import Bus, BusConfig
from common.clock import now_ns
from common.messages import EmgBlock, Header, Health, Hop, NDArray, Probe, encode, frame
from common.streams import Stream
from common.supervisor import free_loopback_port
from tests.procs import wait_until


@pytest.fixture
def pair():
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    a = Bus(BusConfig(listen=[endpoint]), rig="t", service="alpha")
    b = Bus(BusConfig(listen=["tcp/127.0.0.1:0"], connect=[endpoint]), rig="t", service="beta")
    yield a, b
    b.close()
    a.close()


def emg(n: int = 10, c: int = 8) -> EmgBlock:
    return EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(np.ones((n, c), np.float32)))


def test_publisher_numbers_and_traces_and_subscriber_closes_the_hop(pair):
    a, b = pair
    got: list[EmgBlock] = []
    b.subscribe(streams.EMG, got.append)
    pub = a.publisher(streams.EMG)
    wait_until(lambda: (pub.put(emg()), len(got) > 0)[1], 10, "routes to form")
    first = pub._seq
    for _ in range(20):
        pub.put(emg())
    wait_until(lambda: got[-1].header.seq == first + 19, 5, "20 messages")
    seqs = [m.header.seq for m in got if m.header.seq >= first]
    assert seqs == list(range(first, first + 20))
    m = got[-1]
    assert m.header.origin[0].stream == "sensors/emg" and m.header.origin[0].seq == m.header.seq
    assert [h.service for h in m.header.hops] == ["alpha", "beta"]
    assert m.header.hops[0].send_ns >= m.header.hops[0].recv_ns
    assert m.header.hops[1].send_ns == -1  # open until beta publishes something derived from it


def test_garbage_and_wrong_schema_payloads_are_counted_and_never_reach_the_handler(pair):
    a, b = pair
    good: list[EmgBlock] = []
    sub = b.subscribe(streams.EMG, good.append)
    pub = a.publisher(streams.EMG)
    wait_until(lambda: (pub.put(emg()), len(good) > 0)[1], 10, "routes to form")
    time.sleep(0.5)  # let the warm-up messages in flight arrive before taking the baseline
    base = b.counters.snapshot()
    good.clear()
    # a stamp is judged "future" only on a clock whose offset is known: alpha's, asked for by now
    wait_until(lambda: b.clocks.get("alpha") is not None, 10, "alpha's clock offset")
    future = now_ns() + 10**10
    raw = a.session.declare_publisher(sub.key, congestion_control=zenoh.CongestionControl.BLOCK)
    rng = random.Random(7)
    n_random, bad_schema = 10_000, []
    for _ in range(n_random):
        raw.put(rng.randbytes(rng.randint(0, 300)))
    nan_block = np.ones((4, 8), np.float32)
    nan_block[1, 1] = np.nan
    bad_schema = [
        frame(msgspec.msgpack.encode(Health(service="x", status="ok"))),  # valid message, wrong type for the key
        frame(msgspec.msgpack.encode({"type": "EmgBlock", "rate_hz": "fast"})),  # right tag, wrong field types
        frame(msgspec.msgpack.encode(EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(nan_block)))),
        frame(msgspec.msgpack.encode(EmgBlock(rate_hz=-1.0, samples=NDArray.from_numpy(np.ones((4, 8), np.float32))))),
        frame(msgspec.msgpack.encode(EmgBlock(header=Header(stamp_ns=future, hops=[Hop("alpha", future, future)]),
                                              rate_hz=1000.0, samples=NDArray.from_numpy(np.ones((4, 8), np.float32))))),
        frame(msgspec.msgpack.encode(EmgBlock(rate_hz=1e3, samples=NDArray(data=b"123", dtype="<f4", shape=[4, 8])))),
        encode(EmgBlock(rate_hz=1e3, samples=NDArray.from_numpy(np.ones((4, 8), np.float32))))[:-1] + b"\x00",  # bad CRC
    ]  # fmt: skip
    for payload in bad_schema:
        raw.put(payload)
    total_bad = n_random + len(bad_schema)

    def rejected() -> int:
        snap = b.counters.snapshot()
        return sum(v - base.get(k, 0) for k, v in snap.items() if k.startswith("rejected."))

    wait_until(lambda: rejected() >= total_bad, 30, "every bad payload counted")
    pub.put(emg())  # the subscriber still works afterwards
    wait_until(lambda: len(good) == 1, 5, "a good message after the garbage")
    snap = b.counters.snapshot()
    assert rejected() == total_bad
    assert snap["received"] - base["received"] == total_bad + 1
    assert snap.get("rejected.future", 0) - base.get("rejected.future", 0) == 1
    assert snap.get("handler_errors", 0) == 0


def test_a_failing_handler_is_counted_and_the_subscription_survives(pair):
    a, b = pair
    calls = []

    def handler(msg: Probe) -> None:
        calls.append(msg)
        if len(calls) % 2:
            raise RuntimeError("bug in a handler")

    b.subscribe(streams.PROBE.at("probe"), handler)
    pub = a.publisher(streams.PROBE.at("probe"))
    payload = NDArray.from_numpy(np.zeros(1, np.float32))
    wait_until(lambda: (pub.put(Probe(payload=payload)), len(calls) >= 4)[1], 10, "four calls")
    assert b.counters.get("handler_errors") >= 2


def test_queryable_answers_json_and_reports_errors(pair):
    a, b = pair
    a.answer("echo", lambda req: {"echo": req["x"]})
    wait_until(lambda: b.ask("alpha", "echo", {"x": 3}, timeout_s=1) == [{"echo": 3}], 10, "an answer")
    [answer] = b.ask("alpha", "echo", {"y": 1}, timeout_s=2)
    assert "KeyError" in answer["error"]


def test_a_stream_gone_quiet_is_declared_again_with_backoff_and_then_receives(pair):
    a, b = pair
    got: list[EmgBlock] = []
    sub = b.subscribe(streams.EMG, got.append)
    never = b.subscribe(
        Stream("sensors/never", EmgBlock, writer="nobody"), got.append
    )  # nothing ever came: left alone
    pub = a.publisher(streams.EMG)
    wait_until(lambda: (pub.put(emg()), len(got) > 0)[1], 10, "routes to form")
    after_ns = int(b.config.resubscribe_after_s * 1e9)
    quiet_since = sub.last_recv_ns
    assert b.resubscribe_stale(quiet_since + after_ns // 2) == 0  # not quiet long enough
    assert b.resubscribe_stale(quiet_since + after_ns) == 1
    assert b.counters.snapshot()["resubscribed"] == 1 and never.redeclared_ns == 0
    # still quiet: the next try waits twice as long
    assert b.resubscribe_stale(quiet_since + 2 * after_ns) == 0
    assert b.resubscribe_stale(quiet_since + 3 * after_ns) == 1
    # the subscriber declared again receives
    n = len(got)
    wait_until(lambda: (pub.put(emg()), len(got) > n)[1], 10, "samples on the new declaration")
    time.sleep(0.2)
    before = len(got)
    pub.put(emg())
    wait_until(lambda: len(got) == before + 1, 5, "exactly one delivery per sample (old one undeclared)")
    time.sleep(0.2)
    assert len(got) == before + 1


def test_a_stamp_from_a_clock_with_no_offset_yet_is_counted_not_judged(pair):
    """A message whose source clock is unknown (here: a made-up service) is delivered, its
    comparison counted as skipped, and an offset asked for."""
    a, b = pair
    got: list[EmgBlock] = []
    b.subscribe(streams.EMG, got.append)
    raw = a.session.declare_publisher(
        keys.key(a.rig, streams.EMG.name), congestion_control=zenoh.CongestionControl.BLOCK
    )
    stamp = now_ns() + 10**12  # a host whose clock is 1000 s ahead
    msg = EmgBlock(header=Header(stamp_ns=stamp, hops=[Hop("elsewhere", stamp, stamp)]), rate_hz=1e3,
                   samples=NDArray.from_numpy(np.ones((4, 8), np.float32)))  # fmt: skip
    wait_until(lambda: (raw.put(encode(msg)), len(got) > 0)[1], 10, "delivered")
    assert b.counters.get("rejected.future") == 0
    assert b.counters.get("clock.unchecked") >= 1 and "elsewhere" in b.clocks.wanted_ns


def test_a_stamp_past_the_limit_is_judged_against_its_clocks_bound(pair):
    """The bound is computed only once a stamp is past the limit (the hot path skips it below):
    past the limit but within the bound is admitted, past both is rejected."""
    from common.clocksync import Offset, RemoteClock

    a, b = pair
    got: list[EmgBlock] = []
    sub = b.subscribe(streams.EMG, got.append)
    pub = a.publisher(streams.EMG)
    wait_until(lambda: (pub.put(emg()), len(got) > 0)[1], 10, "routes to form")
    time.sleep(0.3)
    wide = RemoteClock()  # offset 0 within ± 1 s (one exchange with a 2 s round trip)
    wide.add(Offset(offset_ns=0, rtt_ns=2_000_000_000, at_ns=now_ns()))
    b.clocks.clocks["gamma"] = wide
    raw = a.session.declare_publisher(sub.key, congestion_control=zenoh.CongestionControl.BLOCK)
    base = b.counters.get("rejected.future")
    got.clear()
    stamps = []
    for ahead_s in (0.1, 0.6, 3.0):  # within the limit (0.2 s), within limit + bound, past both
        stamp = now_ns() + int(ahead_s * 1e9)
        stamps.append(stamp)
        raw.put(encode(EmgBlock(header=Header(stamp_ns=stamp, hops=[Hop("gamma", stamp, stamp)]),
                                rate_hz=1e3, samples=NDArray.from_numpy(np.ones((4, 8), np.float32)))))  # fmt: skip
    wait_until(lambda: len(got) + b.counters.get("rejected.future") - base >= 3, 10, "all three judged")
    assert [m.header.stamp_ns for m in got] == stamps[:2]
    assert b.counters.get("rejected.future") - base == 1
