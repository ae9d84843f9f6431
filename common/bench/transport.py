"""Closed-loop round trip between two processes: plain TCP vs bare zenoh vs our bus.

One run, interleaved: each period sends one ping over each transport in turn (the order rotates)
and waits for its echo, so all of them see the same machine load. Payload: a float32 sEMG-like
block (default 8×50). TCP is the original system's transport; "zenoh" sends raw bytes through
the same session the bus uses, its reply taken by a callback that hands it to the waiting
thread (the bus's own style); "zenoh_fifo" / "zenoh_ring" take it from a handler channel with a
blocking `recv()` in the waiting thread itself, "zenoh_poll" by spinning on `try_recv()`: every
receive style zenoh-python has, so the bus is compared with zenoh at its best; "bus" adds
msgspec encode/decode, header stamping and checks.
"""

from __future__ import annotations

import argparse
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh

from common.bus import Bus, BusConfig
from common.clock import now_ns
from common.messages import Header, NDArray, Probe
from common.stats import summary
from common.streams import Stream
from common.supervisor import free_loopback_port

RIG = "bench"
PING_RAW, PONG_RAW = "bench/zenoh/ping", "bench/zenoh/pong"
# the bare-zenoh receive styles, each on its own pair of keys (bench/zenoh/<style>/ping|pong)
STYLES = ("fifo", "ring", "poll")
# zero-copy on one machine: the ping is written into zenoh shared memory (the echo sends back
# what it received, so the reply travels in shared memory too), taken with a FIFO channel
SHM_KEY = "bench/zenoh/shm"
SHM = {"transport/shared_memory/enabled": True}
# not in the stream table: the benchmark's own streams, never part of a deployment
PING_BUS = Stream("bench/bus/ping", Probe, writer="bench")
PONG_BUS = Stream("bench/bus/pong", Probe, writer="bench")
_LEN = struct.Struct("!I")
CC = zenoh.CongestionControl.BLOCK  # the same congestion control the bus uses for these streams


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("peer closed")
        buf += chunk
    return bytes(buf)


def _tcp_echo_server(port: int) -> None:
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", port))
    srv.listen(1)
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        while True:
            (n,) = _LEN.unpack(_recv_exact(conn, 4))
            conn.sendall(_LEN.pack(n) + _recv_exact(conn, n))
    except (ConnectionError, OSError):
        pass


def echo_main(tcp_port: int, zenoh_endpoint: str) -> None:
    """The far end: echoes on all three transports until stdin closes."""
    threading.Thread(target=_tcp_echo_server, args=(tcp_port,), daemon=True).start()
    with Bus(BusConfig(listen=[zenoh_endpoint], zenoh_overrides=SHM), rig=RIG, service="bench_echo") as bus:
        raw_pong = bus.session.declare_publisher(
            f"myolink/{RIG}/{PONG_RAW}", express=True, congestion_control=CC
        )
        bus.subscribe_raw(f"myolink/{RIG}/{PING_RAW}", lambda s: raw_pong.put(s.payload))
        for style in (*STYLES, "shm"):  # the echo side is the same callback for every style
            pong = bus.session.declare_publisher(
                f"myolink/{RIG}/bench/zenoh/{style}/pong", express=True, congestion_control=CC
            )
            bus.subscribe_raw(f"myolink/{RIG}/bench/zenoh/{style}/ping", lambda s, p=pong: p.put(s.payload))
        bus_pong = bus.publisher(PONG_BUS, express=True)

        def on_ping(msg: Probe) -> None:
            bus_pong.put(Probe(header=Header.derived_from(msg.header), payload=msg.payload))

        bus.subscribe(PING_BUS, on_ping)
        print("ready", flush=True)
        sys.stdin.read()


class _Waiter:
    """Hands a reply from zenoh's callback thread to the measuring thread."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.value: int | None = None

    def set(self, value: int) -> None:
        self.value = value
        self.event.set()

    def wait(self, timeout_s: float) -> int | None:
        ok = self.event.wait(timeout_s)
        self.event.clear()
        return self.value if ok else None


def run_transport_bench(
    n: int = 5000, rate_hz: float = 1000.0, shape: str = "8x50", warmup: int = 200
) -> dict:
    from tqdm import tqdm

    dims = [int(x) for x in shape.lower().split("x")]
    block = np.random.default_rng(0).standard_normal(dims).astype(np.float32)
    tcp_port, z_port = free_loopback_port(), free_loopback_port()
    endpoint = f"tcp/127.0.0.1:{z_port}"
    echo = subprocess.Popen(
        [sys.executable, "-m", "common.bench.transport", "--echo", str(tcp_port), endpoint],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        if echo.stdout.readline().strip() != "ready":
            raise RuntimeError("echo process failed to start")
        return _measure(block, tcp_port, endpoint, n, rate_hz, warmup, tqdm)
    finally:
        echo.stdin.close()
        try:
            echo.wait(5)
        except subprocess.TimeoutExpired:
            echo.kill()


def run_payload_scaling(
    channels: list[int], n: int = 2000, rate_hz: float = 500.0, samples: int = 50
) -> dict:
    """Round trips per payload size: sEMG blocks of `samples` × C float32 for each C (an 8-channel
    armband to 256-channel high-density grids, ~1.6 to ~51 KB), each size its own interleaved run."""
    sizes = {}
    for c in channels:
        r = run_transport_bench(n=n, rate_hz=rate_hz, shape=f"{samples}x{c}", warmup=min(200, n // 5))
        sizes[str(c)] = {
            "payload_bytes": samples * c * 4,
            **{k: v for k, v in r.items() if isinstance(v, dict) and k != "config"},
            "ratio_bus_vs_zenoh_best_p50": r["ratio_bus_vs_zenoh_best_p50"],
            "ratio_bus_vs_zenoh_best_p99": r["ratio_bus_vs_zenoh_best_p99"],
        }
    return {"sizes": sizes, "config": {"n": n, "rate_hz": rate_hz, "samples": samples, "dtype": "float32"}}


def _measure(block, tcp_port, endpoint, n, rate_hz, warmup, tqdm) -> dict:
    timeout_s = 0.5
    sock = socket.create_connection(("127.0.0.1", tcp_port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    raw_bytes = bytearray(block.tobytes())
    with Bus(
        BusConfig(listen=["tcp/127.0.0.1:0"], connect=[endpoint], zenoh_overrides=SHM),
        rig=RIG,
        service="bench_client",
    ) as bus:
        raw_wait, bus_wait = _Waiter(), _Waiter()
        raw_ping = bus.session.declare_publisher(
            f"myolink/{RIG}/{PING_RAW}", express=True, congestion_control=CC
        )
        bus.subscribe_raw(
            f"myolink/{RIG}/{PONG_RAW}", lambda s: raw_wait.set(int.from_bytes(s.payload.to_bytes()[:8]))
        )
        bus_ping = bus.publisher(PING_BUS, express=True)
        bus.subscribe(PONG_BUS, lambda m: bus_wait.set(m.header.origin[0].seq))
        payload = NDArray.from_numpy(block)

        def tcp(i: int) -> bool:
            raw_bytes[:8] = i.to_bytes(8)
            sock.sendall(_LEN.pack(len(raw_bytes)) + raw_bytes)
            (m,) = _LEN.unpack(_recv_exact(sock, 4))
            return int.from_bytes(_recv_exact(sock, m)[:8]) == i

        def zen(i: int) -> bool:
            raw_bytes[:8] = i.to_bytes(8)
            raw_ping.put(bytes(raw_bytes))
            return raw_wait.wait(timeout_s) == i

        seq = {"bus": 0}

        def bus_rt(i: int) -> bool:
            expected = seq["bus"]
            seq["bus"] += 1
            bus_ping.put(Probe(header=Header(stamp_ns=now_ns()), payload=payload))
            return bus_wait.wait(timeout_s) == expected

        transports = {"tcp": tcp, "zenoh": zen, "bus": bus_rt}
        for style in STYLES:
            transports[f"zenoh_{style}"] = _ChannelRoundTrip(bus.session, style, raw_bytes, timeout_s)
        shm_note = ""
        try:
            transports["zenoh_shm"] = _ChannelRoundTrip(bus.session, "shm", raw_bytes, timeout_s, shm=True)
        except Exception as e:  # a build or a machine without zenoh's shared memory: said, not fatal
            shm_note = f"zenoh shared memory unavailable: {e}"
        # routes take a moment to form: ping each until the first echo comes back
        deadline = time.monotonic() + 15
        for name, fn in transports.items():
            while name != "tcp" and not fn(0) and time.monotonic() < deadline:
                pass
        rtts: dict[str, list[float]] = {k: [] for k in transports}
        lost = dict.fromkeys(transports, 0)
        names = list(transports)
        period = 1.0 / rate_hz
        next_t = time.perf_counter()
        for i in tqdm(range(warmup + n), desc="round trips", unit="rt", mininterval=1.0, file=sys.stderr):
            order = names[i % len(names) :] + names[: i % len(names)]
            for name in order:
                t0 = time.perf_counter_ns()
                ok = transports[name](i + 1)
                dt = (time.perf_counter_ns() - t0) / 1e3
                if i >= warmup:
                    if ok:
                        rtts[name].append(dt)
                    else:
                        lost[name] += 1
                # a lost reply may still arrive later: drain it so the next wait is clean
                raw_wait.event.clear()
                bus_wait.event.clear()
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()
    sock.close()
    out: dict = {}
    for name in names:
        s = summary(rtts[name], "us") if rtts[name] else {"p50_us": None, "p99_us": None, "n": 0}
        s["lost"] = lost[name]
        out[name] = s
    out["ratio_bus_vs_zenoh_p50"] = round(out["bus"]["p50_us"] / out["zenoh"]["p50_us"], 4)
    if "zenoh_shm" in transports:
        out["zenoh_shm"]["replies_in_shared_memory"] = transports["zenoh_shm"].shm_used
    styles = ("zenoh", *(f"zenoh_{s}" for s in STYLES))
    best_p50 = min(styles, key=lambda k: out[k]["p50_us"])
    best_p99 = min(styles, key=lambda k: out[k]["p99_us"])
    out["zenoh_fastest_style"] = {"p50": best_p50, "p99": best_p99}
    out["ratio_bus_vs_zenoh_best_p50"] = round(out["bus"]["p50_us"] / out[best_p50]["p50_us"], 4)
    out["ratio_bus_vs_zenoh_best_p99"] = round(out["bus"]["p99_us"] / out[best_p99]["p99_us"], 4)
    if shm_note:
        out["zenoh_shm"] = {"note": shm_note}
    out["config"] = {
        "n": n,
        "rate_hz": rate_hz,
        "payload": list(block.shape),
        "dtype": "float32",
        "interleaved": True,
    }
    return out


class _ChannelRoundTrip:
    """A round trip whose reply is taken from a handler channel by the waiting thread itself.

    zenoh-python's blocking `recv()` has no timeout; so that a lost reply cannot hang the run, a
    watchdog thread puts a sentinel (seq 0, never a real one) on the reply key once a wait
    outlasts `timeout_s`, and the round trip counts as lost."""

    def __init__(self, session: zenoh.Session, style: str, raw_bytes: bytearray, timeout_s: float,
                 shm: bool = False) -> None:  # fmt: skip
        base = f"myolink/{RIG}/bench/zenoh/{style}"
        self.style, self.raw_bytes, self.timeout_s = style, raw_bytes, timeout_s
        self.shm = zenoh.shm.ShmProvider.default_backend(64 * max(len(raw_bytes), 4096)) if shm else None
        self.shm_used = 0  # replies that came back in shared memory
        self.ping = session.declare_publisher(f"{base}/ping", express=True, congestion_control=CC)
        self.sentinel = session.declare_publisher(f"{base}/pong", express=True, congestion_control=CC)
        handler = zenoh.handlers.RingChannel(64) if style == "ring" else zenoh.handlers.FifoChannel(64)
        self.sub = session.declare_subscriber(f"{base}/pong", handler)
        self.deadline = float("inf")
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        while True:
            time.sleep(self.timeout_s / 5)
            if time.perf_counter() > self.deadline:
                self.deadline = float("inf")
                self.sentinel.put(bytes(8))

    def __call__(self, i: int) -> bool:
        while self.sub.try_recv() is not None:  # a late reply to an earlier, lost ping
            pass
        self.raw_bytes[:8] = i.to_bytes(8)
        if self.style == "poll":
            deadline = time.perf_counter() + self.timeout_s
            self.ping.put(bytes(self.raw_bytes))
            sample = None
            while sample is None and time.perf_counter() < deadline:
                sample = self.sub.try_recv()
        else:
            self.deadline = time.perf_counter() + self.timeout_s
            self.ping.put(self._payload())
            sample = self.sub.recv()
            self.deadline = float("inf")
        if self.shm is not None and sample is not None and sample.payload.as_shm() is not None:
            self.shm_used += 1
        return sample is not None and int.from_bytes(sample.payload.to_bytes()[:8]) == i

    def _payload(self):
        if self.shm is None:
            return bytes(self.raw_bytes)
        buf = self.shm.alloc(len(self.raw_bytes), zenoh.shm.BlockOn(zenoh.shm.GarbageCollect()))
        buf[:] = self.raw_bytes
        return zenoh.ZBytes(buf)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--echo", nargs=2, metavar=("TCP_PORT", "ZENOH_ENDPOINT"), required=True)
    a = ap.parse_args()
    echo_main(int(a.echo[0]), a.echo[1])
