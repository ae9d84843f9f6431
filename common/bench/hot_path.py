"""`myolink bench hot-path`: what each step of the bus's send and receive paths costs, in-process.

The round trip (`bench transport`) says how much the bus adds to bare zenoh; this says where it
goes. Each step runs alone over the same message many times (fastest of repeated timings, µs per
call), for the payload sizes of an 8-channel armband and of high-density grids (64, 256
channels), 50 samples a block: stamping and numbering on send, msgpack encoding, CRC-32 on
each side, msgpack decoding against the stream's type, the content check, the receive hop of
the trace, and zenoh's own `payload.to_bytes()` copy.

`round_trip_steps` breaks down the round trip of `bench transport` itself (its Probe of 8×50
float32) step by step on a real bus session, each step timed twice: warm (back to back, the
figure a tight loop gives) and cold (one call per period after a sleep, as a service's thread
meets it when a message wakes it at 1 kHz: caches and branch predictors cold, and the machine's
other load in between). Cold is what the round trip pays; warm only ranks the steps.
"""

from __future__ import annotations

import threading
import time
import timeit
import zlib
from collections.abc import Callable

import msgspec
import numpy as np
import zenoh

from common.bus import Bus, BusConfig
from common.clocksync import Offset, RemoteClock
from common.messages import EmgBlock, Header, Hop, NDArray, Probe, encode, unframe
from common.streams import Stream

SAMPLES = 50


def _emg(channels: int) -> EmgBlock:
    block = np.random.default_rng(0).standard_normal((SAMPLES, channels)).astype(np.float32)
    header = Header(stamp_ns=time.monotonic_ns(), hops=[Hop("acquisition", 1, 2)])
    return EmgBlock(header=header, rate_hz=1000.0, samples=NDArray.from_numpy(block))


def _per_call_us(fn, number: int) -> float:
    """The fastest of 7 runs of `number` calls (timeit's rule: on a shared machine the slower runs
    are other processes' time, not the step's)."""
    runs = timeit.repeat(fn, number=number, repeat=7)
    return float(min(runs)) / number * 1e6


def _steps_us(channels: int, number: int) -> dict:
    """µs per call of each step for one payload size."""
    msg = _emg(channels)
    body = msgspec.msgpack.encode(msg)
    payload = encode(msg)
    decode = msgspec.msgpack.Decoder(EmgBlock).decode
    decoded = decode(body)
    hops = decoded.header.hops
    n = max(number * 8 // channels, 200)
    steps = {
        "encode_msgpack": _per_call_us(lambda: msgspec.msgpack.encode(msg), n),
        "crc32_send": _per_call_us(lambda: zlib.crc32(body), n),
        "crc32_check_receive": _per_call_us(lambda: unframe(payload), n),
        "decode_msgpack": _per_call_us(lambda: decode(body), n),
        "check_content": _per_call_us(decoded.check, n),
        "trace_receive_hop": _per_call_us(lambda: hops.append(Hop("robot", 3)) or hops.pop(), n),
        "bytes_copy": _per_call_us(lambda: bytes(payload), n),
    }
    steps["total_send"] = steps["encode_msgpack"] + steps["crc32_send"]
    steps["total_receive"] = sum(
        steps[k] for k in ("crc32_check_receive", "decode_msgpack", "check_content", "trace_receive_hop")
    )
    return {"payload_bytes": len(payload), **{k: round(v, 3) for k, v in steps.items()}}


def run_hot_path_bench(channels: tuple[int, ...] = (8, 64, 256), number: int = 2000) -> dict:
    return {"samples_per_block": SAMPLES, "sizes": {str(c): _steps_us(c, number) for c in channels}}


# the benchmark's own streams, never part of a deployment
_STEPS_IN = Stream("bench/hot/in", Probe, writer="bench")
_STEPS_OUT = Stream("bench/hot/out", Probe, writer="bench")
_PEER = "bench_peer"  # the sender whose clock the receive side checks stamps against


def _cold_us(fn: Callable[[], object], calls: int, period_s: float) -> float:
    """Median µs of single calls, each after sleeping one period."""
    times = []
    for _ in range(calls):
        time.sleep(period_s)
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times)) / 1e3


def _peer_clock(now: int) -> RemoteClock:
    """A remote clock as the bus holds one after a minute of exchanges (24, every 2.5 s)."""
    rc = RemoteClock()
    for k in range(24):
        rc.add(Offset(offset_ns=1_000 + k, rtt_ns=200_000, at_ns=now - (24 - k) * 2_500_000_000))
    return rc


def _a_sample(bus: Bus, payload: bytes) -> zenoh.Sample:
    """A real zenoh sample carrying `payload` (published and taken back on one session)."""
    key = f"myolink/{bus.rig}/bench/hot/sample"
    sub = bus.session.declare_subscriber(key, zenoh.handlers.FifoChannel(4))
    try:
        bus.session.declare_publisher(key).put(payload)
        return sub.recv()
    finally:
        sub.undeclare()


def round_trip_steps(calls: int = 300, period_s: float = 0.001, number: int = 200) -> dict:
    """µs per step (warm and cold) of the bus's two sides for `bench transport`'s message.

    Send: the echo's new header (derived from what it received), building the Probe, encode +
    CRC, the fault lookup, zenoh's put; and the whole `Publisher.put` (numbering and stamping
    included). Receive: zenoh's `to_bytes()`, CRC check, decode, the clock check
    (offset, and the bound only a stamp past the limit needs), the trace hop, the counter, the
    hand-off to a waiting thread; and the whole `_on_sample`, without zenoh's own dispatch."""
    block = np.random.default_rng(0).standard_normal((8, 50)).astype(np.float32)
    array = NDArray.from_numpy(block)
    with Bus(BusConfig(listen=["tcp/127.0.0.1:0"]), rig="bench", service="bench_hot") as bus:
        now = time.monotonic_ns()
        bus.clocks.clocks[_PEER] = peer = _peer_clock(now)
        pub = bus.publisher(_STEPS_OUT, express=True)
        handed = threading.Event()
        sub = bus.subscribe(_STEPS_IN, lambda m: handed.set())
        sent_header = Header(stamp_ns=now, hops=[Hop(_PEER, now - 1000, now)])
        wire = encode(Probe(header=sent_header, payload=array))
        sample = _a_sample(bus, wire)
        body = wire[:-4]
        decode = msgspec.msgpack.Decoder(Probe).decode
        received = decode(body)
        received.header.hops.append(Hop("bench_hot", now))  # as the bus leaves it for the handler
        counts = bus.counters.values
        faults = bus.faults
        hops = received.header.hops

        def reply() -> Probe:
            return Probe(header=Header.derived_from(received.header), payload=array)

        steps: dict[str, Callable[[], object]] = {
            "floor.empty_call": lambda: None,  # the timing's own cost: subtract it from the others
            "send.derive_header": lambda: Header.derived_from(received.header),
            "send.build_probe": lambda: Probe(header=sent_header, payload=array),
            "send.encode_and_crc": lambda: encode(received),
            "send.crc_only": lambda: zlib.crc32(body),
            "send.fault_lookup": lambda: faults.active,
            "send.zenoh_put": lambda: pub._z.put(wire),
            "send.whole_put": lambda: pub.put(reply()),
            "receive.to_bytes": lambda: sample.payload.to_bytes(),
            "receive.crc_check": lambda: unframe(wire),
            "receive.decode": lambda: decode(body),
            "receive.clock_offset": lambda: received.header.stamp_ns - peer.offset_at(now) - now,
            "receive.clock_bound": lambda: peer.uncertainty_at(now),
            "receive.trace_hop": lambda: hops.append(Hop("bench_hot", now)) or hops.pop(),
            "receive.counter": lambda: counts.__setitem__("received", counts["received"] + 1),
            "receive.hand_off": lambda: handed.set() or handed.clear(),
            "receive.whole_on_sample": lambda: sub._on_sample(sample),
        }
        out = {}
        for name, fn in steps.items():
            out[name] = {
                "warm_us": round(_per_call_us(fn, number), 3),
                "cold_us": round(_cold_us(fn, calls, period_s), 3),
            }
    note = ("send.whole_put includes derive_header and build_probe (a new message each call); the "
            "clock bound is computed only for a stamp already past the limit (common/bus.py)")  # fmt: skip
    return {"message": "Probe 8x50 float32", "payload_bytes": len(wire), "cold_period_s": period_s,
            "cold_calls": calls, "steps": out, "note": note}  # fmt: skip
