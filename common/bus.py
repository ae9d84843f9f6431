"""The typed bus over Eclipse Zenoh: the only place that opens sessions, encodes and decodes.

Streams come from the stream table (common/streams.py). A publisher refuses a message of
another type than its stream's, numbers and stamps what it sends; a subscriber decodes against
the stream's type, checks content, and counts and drops whatever is bad, so a malformed payload
never reaches a handler and never crashes a service (docs/architecture.md, "Bad input").
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import threading
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar

import msgspec
import zenoh

from common import keys
from common.clock import now_ns
from common.clocksync import OffsetTracker
from common.faults import FaultInjector, FaultSpec
from common.health import BurstLog, Counters
from common.messages import OPEN_HOP, BadMessage, CorruptFrame, Hop, Message, Origin, encode, unframe
from common.streams import Stream

log = logging.getLogger("myolink.bus")
M = TypeVar("M", bound=Message)

# a stamp more than 200 ms ahead of our clock (mapped through its clock's measured offset, plus
# that offset's uncertainty) is rejected
DEFAULT_MAX_FUTURE_NS = 200_000_000


class BusConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a service joins the zenoh network (explicit endpoints, no multicast)."""

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = msgspec.field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = []
    lease_ms: int = 1000  # a frozen peer is noticed within about this long
    lowlatency: bool = False  # zenoh's low-latency transport: ~20 % lower p50, but no QoS/priorities
    max_future_ns: int = DEFAULT_MAX_FUTURE_NS
    zenoh_config_file: str = ""  # a zenoh json5 file applied first (TLS, auth, ACL)
    zenoh_overrides: dict[str, Any] = {}  # zenoh config path -> value, applied last
    credentials_dir: str = ""  # from `myolink security init`: authenticate (and TLS if ca.pem is there)
    faults: list[FaultSpec] = []  # injected on this process's publishers (common/faults.py)
    fault_seed: int = 0
    user: str = ""  # zenoh username; default: the service's name (the ACL's roles are by name)
    # a stream that was flowing and then went quiet this long is declared again (0: never), with
    # the wait doubling up to 30 s while it stays quiet. Seen after a router restart: one
    # subscriber on a client never got its samples again while the others recovered.
    resubscribe_after_s: float = 2.0


def zenoh_config(cfg: BusConfig, service: str = "", rig: str = "") -> zenoh.Config:
    conf = zenoh.Config.from_file(cfg.zenoh_config_file) if cfg.zenoh_config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    if cfg.credentials_dir:
        from common.security import client_settings, identity

        credentials = Path(cfg.credentials_dir)
        user = cfg.user or (identity(credentials, service, rig) if rig else service)
        for path, value in client_settings(credentials, user).items():
            conf.insert_json5(path, json.dumps(value))
    if cfg.listen and cfg.mode != "client":  # a client only connects
        conf.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    if cfg.connect:
        conf.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    conf.insert_json5("scouting/multicast/enabled", "false")  # it would leave the machine
    conf.insert_json5("timestamping/enabled", "true")
    conf.insert_json5("transport/link/tx/lease", str(int(cfg.lease_ms)))
    if cfg.lowlatency:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    for path, value in cfg.zenoh_overrides.items():
        conf.insert_json5(path, json.dumps(value))
    return conf


class Publisher(Generic[M]):
    """Publishes one stream; numbers messages, closes the sender's hop and seeds the origin."""

    def __init__(self, bus: Bus, stream: Stream[M], z: zenoh.Publisher) -> None:
        self.stream = stream.name
        self.type = stream.type
        self.key = keys.key(bus.rig, stream.name)
        self._bus = bus
        self._z = z
        self._seq = 0
        self._counts = bus.counters.values
        self._service = bus.service
        self._faults = bus.faults

    def put(self, msg: M) -> None:
        if not isinstance(msg, self.type):  # caught here, not as `rejected.decode` far away
            raise TypeError(f"{self.stream} carries {self.type.__name__}, not {type(msg).__name__}")
        h = msg.header
        seq = h.seq = self._seq
        self._seq = seq + 1
        send = now_ns()
        if not h.stamp_ns:
            h.stamp_ns = send
        hops = h.hops
        if hops and hops[-1].send_ns == OPEN_HOP:
            hops[-1].send_ns = send
        else:  # a source: its "receive" is the moment the data was measured
            hops.append(Hop(self._service, h.stamp_ns, send))
            if not h.origin:
                h.origin = [Origin(self.stream, seq, h.stamp_ns)]
        self.put_encoded(encode(msg))

    def wait_matched(self, timeout_s: float) -> bool:
        """Block until some subscriber matches this key (or timeout); True if one does.

        A source that starts before its consumers would otherwise publish into the void."""
        deadline = now_ns() + int(timeout_s * 1e9)
        while not self._z.matching_status.matching:
            if now_ns() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def put_encoded(self, payload: bytes) -> None:
        """Send an encoded message (replay, benchmarks, and put): through the injected faults, if any."""
        faults = self._faults
        link = faults.link(self.stream) if faults.active else None
        if link is None:
            self._z.put(payload)
        else:
            link.send(payload, self._z.put)
        self._counts["published"] += 1


class Subscription(Generic[M]):
    """One typed subscription: a callback handler, or a bounded queue the service loop drains."""

    def __init__(
        self,
        bus: Bus,
        stream: Stream[M],
        handler: Callable[[M], None] | None,
        queue_size: int,
        trace: bool,
    ) -> None:
        self.stream = stream.name
        self.key = keys.key(bus.rig, stream.name)
        self._bus = bus
        msg_type = stream.type
        self._decode = msgspec.msgpack.Decoder(msg_type).decode
        self._counts = bus.counters.values
        self._check = msg_type.check if msg_type.check is not Message.check else None
        self._handler = handler
        self._queue: collections.deque[M] = collections.deque(maxlen=queue_size)
        self._trace = trace
        # read on every message: looked up once here (the bus never replaces them)
        self._clocks = bus.clocks.clocks
        self._max_future_ns = bus.config.max_future_ns
        self._service = bus.service
        self.last_recv_ns: int | None = None
        self.latest: M | None = None
        self.redeclared_ns = 0
        self.quiet_redeclares = 0  # declared again since the last message (the backoff's exponent)
        self._z = bus.session.declare_subscriber(self.key, self._on_sample)

    def redeclare(self, now: int) -> None:
        """Undeclare and declare this subscriber again, so the router learns of it afresh."""
        with contextlib.suppress(zenoh.ZError):
            self._z.undeclare()
        self._z = self._bus.session.declare_subscriber(self.key, self._on_sample)
        self.redeclared_ns = now
        self.quiet_redeclares += 1

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # the hot path (every message of every stream): kept to as few Python steps as possible,
        # since each costs microseconds when the loop wakes up cold at 1 kHz
        recv = now_ns()
        bus = self._bus
        self._counts["received"] += 1
        try:
            msg = self._decode(unframe(sample.payload.to_bytes()))
            if self._check is not None:
                self._check(msg)
        except CorruptFrame as e:
            bus.reject("integrity", str(sample.key_expr), e)
            return
        except (msgspec.DecodeError, msgspec.ValidationError) as e:
            bus.reject("decode", str(sample.key_expr), e)
            return
        except (BadMessage, ValueError, TypeError) as e:
            bus.reject("invalid", str(sample.key_expr), e)
            return
        header = msg.header
        hops = header.hops
        if hops:  # the stamp is on the source's clock (its first hop): compare only through its offset
            source = hops[0].service
            remote = self._clocks.get(source)
            if remote is None:
                self._counts["clock.unchecked"] += 1  # no offset known yet: skipped, and asked for
                bus.clocks.want(source)
            else:
                ahead = header.stamp_ns - remote.offset_at(recv) - recv
                # the bound is never negative, so only a stamp already past the limit costs its
                # computation (a minimum over the clock's recent exchanges)
                limit = self._max_future_ns
                if ahead > limit and ahead > limit + remote.uncertainty_at(recv):
                    bus.reject(
                        "future", str(sample.key_expr), f"stamp {ahead} ns in the future of {source}'s clock"
                    )
                    return
        if self._trace:
            hops.append(Hop(self._service, recv))
        self.last_recv_ns = recv
        self.latest = msg
        if self._handler is None:
            if len(self._queue) == self._queue.maxlen:
                bus.counters.add("dropped_queue")
            self._queue.append(msg)
            return
        try:
            self._handler(msg)
        except Exception as e:  # a handler bug must not kill zenoh's thread or the service
            bus.counters.add("handler_errors")
            bus.burst_log.warning(f"handler:{self.stream}", f"handler for {self.stream} failed: {e!r}")

    @property
    def depth(self) -> int:
        return len(self._queue)

    def drain(self) -> list[M]:
        out = []
        while self._queue:
            out.append(self._queue.popleft())
        return out

    def age_ns(self, now: int | None = None) -> int | None:
        """How long since the last good message, or None if none arrived yet."""
        if self.last_recv_ns is None:
            return None
        return (now_ns() if now is None else now) - self.last_recv_ns

    def undeclare(self) -> None:
        self._z.undeclare()


def reply_dict(payload: bytes, ok: bool) -> dict:
    """A control reply as a dict. Ours are JSON objects; zenoh's own error replies are not (one
    with an empty payload came from a service shutting down mid-query, and decoding it killed
    the clock-sync thread): anything else becomes {'error': what it said}."""
    try:
        answer = json.loads(payload) if payload else None
    except (ValueError, UnicodeDecodeError):
        answer = None
    if isinstance(answer, dict):
        return answer
    text = payload.decode("utf-8", "replace").strip()
    return {"error": text or ("an empty reply" if ok else "an error reply without a message")}


class Bus:
    """A zenoh session for one service of one rig. Use as a context manager: it always closes."""

    def __init__(self, config: BusConfig, *, rig: str, service: str) -> None:
        self.config = config
        self.rig = keys.check_chunk(rig)
        self.service = keys.check_chunk(service, "service")
        self.counters = Counters()
        self.burst_log = BurstLog(log)
        self.clock = now_ns  # a service reads time here, so a test's fake bus can move it
        self._subscriptions: list[Subscription] = []
        self._declared: list[Any] = []
        self._lock = threading.Lock()
        seed = config.fault_seed * 1_000_003 + zlib.crc32(service.encode())  # per service, reproducible
        self.faults = FaultInjector(config.faults, self.counters, seed=seed)
        try:
            self.session = zenoh.open(zenoh_config(config, service, rig))
        except zenoh.ZError as e:  # no router, wrong credentials, TLS refused
            where = ", ".join(config.connect) or "no connect endpoint"
            raise ConnectionError(
                f"{service}: cannot open a zenoh {config.mode} session ({where}): {e}"
            ) from None
        # this process's clock, for the others' offsets; and theirs, for the stamps it receives
        self.answer("clock", lambda _req: {"mono_ns": self.clock()})
        self.clocks = OffsetTracker(self.ask, self.clock, own=self.service)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        with self._lock:
            if self.session.is_closed():
                return
            self.faults.close()
            self.clocks.stop()
            try:
                for entity in reversed(self._declared):
                    with contextlib.suppress(zenoh.ZError):
                        entity.undeclare()
            finally:
                self.session.close()  # an open session hangs the process at exit

    def reject(self, reason: str, key: str, error: object) -> None:
        self.counters.add(f"rejected.{reason}")
        self.burst_log.warning(f"reject:{reason}:{key}", f"rejected a message on {key} ({reason}): {error}")

    # -- streams -------------------------------------------------------------------------------
    def publisher(
        self, stream: Stream[M], *, reliable: bool = True, express: bool | None = None
    ) -> Publisher[M]:
        """`reliable` blocks on congestion instead of dropping (control and recording).

        Best-effort (drop on congestion) is a per-stream choice for data where the newest sample
        is all that matters; stalls then lose bursts of ~20 samples at 1 kHz. `express` defaults
        to the stream table's choice.
        """
        if stream.is_family:
            raise ValueError(f"publish to one member of {stream.name}: stream.at(name)")
        if express is None:
            express = stream.express
        cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
        key = keys.key(self.rig, stream.name)
        z = self.session.declare_publisher(key, congestion_control=cc, express=express)
        self._declared.append(z)
        return Publisher(self, stream, z)

    def subscribe(
        self,
        stream: Stream[M],
        handler: Callable[[M], None] | None = None,
        *,
        queue_size: int = 1000,
        trace: bool = True,
        sporadic: bool = False,
    ) -> Subscription[M]:
        """A family (`sensors/imu/*`) subscribes to every member. `sporadic`: events rather than a
        flow (cues), never declared again for being quiet."""
        sub = Subscription(self, stream, handler, queue_size, trace)
        self._declared.append(sub)
        if not sporadic:
            self._subscriptions.append(sub)
        return sub

    def resubscribe_stale(self, now: int) -> int:
        """Declare again every subscription that was receiving and has gone quiet (see
        BusConfig.resubscribe_after_s); return how many. The service loop calls it twice a second."""
        after_ns = self.config.resubscribe_after_s * 1e9
        if after_ns <= 0:
            return 0
        n = 0
        for sub in self._subscriptions:
            if sub.last_recv_ns is None or now - sub.last_recv_ns < after_ns:
                continue
            if sub.last_recv_ns > sub.redeclared_ns:
                sub.quiet_redeclares = 0  # it received since it was last declared again
            wait_ns = min(after_ns * 2**sub.quiet_redeclares, 30e9)
            if now - max(sub.redeclared_ns, sub.last_recv_ns) >= wait_ns:
                sub.redeclare(now)
                self.counters.add("resubscribed")
                self.burst_log.warning(f"resubscribe:{sub.stream}",
                                       f"{sub.stream} quiet for {(now - sub.last_recv_ns) / 1e9:.1f} s: declared its subscriber again")  # fmt: skip
                n += 1
        return n

    def subscribe_raw(self, key_expr: str, handler: Callable[[zenoh.Sample], None]) -> zenoh.Subscriber:
        """Undecoded samples on any key expression (the recorder, the benchmark)."""
        z = self.session.declare_subscriber(key_expr, handler)
        self._declared.append(z)
        return z

    # -- control ---------------------------------------------------------------------------------
    def answer(self, verb: str, handler: Callable[[dict], dict]) -> None:
        """This service's control endpoint `ctl/<service>/<verb>`, taking and answering JSON."""
        key = keys.key(self.rig, keys.ctl(self.service, verb))

        def on_query(query: zenoh.Query) -> None:
            try:
                raw = query.payload.to_bytes() if query.payload is not None else b""
                request = json.loads(raw) if raw else {}
                answer = handler(request)
                query.reply(key, json.dumps(answer))
            except Exception as e:
                self.counters.add("ctl_errors")
                query.reply_err(json.dumps({"error": f"{type(e).__name__}: {e}"}))

        self._declared.append(self.session.declare_queryable(key, on_query))

    def ask(self, service: str, verb: str, request: dict | None = None, timeout_s: float = 5.0) -> list[dict]:
        """Ask `ctl/<service>/<verb>` (service may be `*`); each answering service gives one dict
        (errors as {'error': ...})."""
        answers = []
        key = keys.key(self.rig, keys.ctl(service, verb) if service != "*" else f"ctl/*/{verb}")
        replies = self.session.get(key, payload=json.dumps(request or {}), timeout=timeout_s)
        for reply in replies:
            ok = reply.ok is not None
            answers.append(reply_dict((reply.ok if ok else reply.err).payload.to_bytes(), ok))
        return answers

    # -- liveliness ------------------------------------------------------------------------------
    def declare_alive(self) -> None:
        self._declared.append(
            self.session.liveliness().declare_token(keys.key(self.rig, keys.alive(self.service)))
        )

    def watch_alive(self, on_change: Callable[[str, bool, int], None]) -> None:
        """Call on_change(service, alive, stamp_ns) as liveliness tokens of this rig come and go."""
        prefix = keys.key(self.rig, "alive/")

        def on_sample(sample: zenoh.Sample) -> None:
            service = str(sample.key_expr)[len(prefix) :]
            on_change(service, sample.kind == zenoh.SampleKind.PUT, now_ns())

        z = self.session.liveliness().declare_subscriber(prefix + "*", on_sample, history=True)
        self._declared.append(z)
