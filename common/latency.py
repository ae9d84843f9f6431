"""Per-hop and end-to-end latency from the header traces in a recording (docs/architecture.md, "Messages").

For every recorded message: end to end = recorder receive time − oldest origin stamp; each hop
splits into transport (its receive − the previous hop's send) and processing (its send − its
receive). Stamps are each host's CLOCK_MONOTONIC: every one is mapped onto the recorder's clock
through the offsets the recorder measured while recording (`clock/offsets`), interpolated in time.
"""

from __future__ import annotations

import bisect
from collections import defaultdict
from pathlib import Path
from typing import Any

import msgspec

from common import keys, streams
from common.mcap_io import McapReader, of_streams
from common.messages import Header
from common.stats import summary

SKIP_PREFIXES = ("health/", streams.CLOCK_OFFSETS.name)
# the end-to-end paths, command applied − the sensor stamp behind it (also `myolink study scale`'s)
SEMG_TO_FINGER = "sEMG → finger actuation"
SEMG_TO_PROSTHESIS = "sEMG → prosthesis actuation"
IMU_TO_JOINT = "IMU → arm joint actuation"


class _HeaderOnly(msgspec.Struct):
    header: Header = msgspec.field(default_factory=Header)
    # RobotState: when the commands behind it were applied (end to end = applied − origin)
    hand_applied_ns: int = 0
    arm_applied_ns: int = 0
    arm_command: Header | None = None
    applied_ns: int = 0  # ProsthesisState: when the intent behind it was applied


_decoder = msgspec.json.Decoder(_HeaderOnly)


class OffsetTimeline:
    """Every recorded offset (service clock − recorder clock) over the recording, interpolated
    linearly at a recorder time, so a drifting clock is followed rather than frozen at one value."""

    def __init__(self, path: str | Path) -> None:
        reader = McapReader(path)
        self.points: dict[str, list[tuple[int, int, int]]] = defaultdict(list)  # (t, offset, ± bound)
        for m in reader.messages(only=of_streams(streams.CLOCK_OFFSETS.name)):
            if m.key.endswith("/" + streams.CLOCK_OFFSETS.name):
                msg = m.decode()
                t = m.log_time_ns - reader.report.wall_minus_monotonic_ns
                for service, offset in msg.offset_ns.items():
                    bound = msg.uncertainty_ns.get(service, msg.rtt_ns.get(service, 0) // 2)
                    self.points[service].append((t, offset, bound))
        for pts in self.points.values():
            pts.sort()

    def __call__(self, service: str, t: int) -> int:
        pts = self.points.get(service)
        if not pts:
            return 0  # one host: no offset
        i = bisect.bisect_left(pts, (t,))
        if i == 0:
            return pts[0][1]
        if i == len(pts):
            return pts[-1][1]
        (t0, o0, _), (t1, o1, _) = pts[i - 1], pts[i]
        return int(o0 + (o1 - o0) * (t - t0) / max(t1 - t0, 1))

    def note(self) -> str:
        if not self.points:
            return "CLOCK_MONOTONIC of one host (no clock offsets were recorded)"
        worst = max(abs(p[1]) for pts in self.points.values() for p in pts) / 1e6
        bound = max(p[2] for pts in self.points.values() for p in pts[1:] or pts) / 1e3
        return (f"each service's CLOCK_MONOTONIC mapped to the recorder's by NTP-style offsets over ctl/*/clock, "
                f"interpolated over time (largest |offset| {worst:.3f} ms, known to ± {bound:.0f} µs)")  # fmt: skip

    def last_us(self) -> dict[str, float]:
        return {s: pts[-1][1] / 1e3 for s, pts in self.points.items()}

    def bounds_us(self) -> dict[str, float]:
        return {s: pts[-1][2] / 1e3 for s, pts in self.points.items()}


def analyse(path: str | Path) -> dict[str, Any]:
    off = OffsetTimeline(path)  # off(service, t): service clock − recorder clock at t; 0 for one host
    reader = McapReader(path)
    e2e: dict[str, list[float]] = defaultdict(list)
    to_rec: dict[str, list[float]] = defaultdict(list)
    hop_names: dict[str, tuple[str, ...]] = {}  # per stream, its longest chain of services
    transport: dict[tuple[str, tuple[str, ...], int], list[float]] = defaultdict(list)
    processing: dict[tuple[str, tuple[str, ...], int], list[float]] = defaultdict(list)
    applied: dict[str, list[float]] = defaultdict(list)
    for m in reader.messages(only=lambda key: not key.split("/", 2)[-1].startswith(SKIP_PREFIXES)):
        _, stream = keys.stream_of(m.key)
        msg = _decoder.decode(m.data)
        h = msg.header
        if not h.hops:
            continue
        recv = m.log_time_ns - reader.report.wall_minus_monotonic_ns
        # origins are in the source's clock (the first hop), the rest in each hop's own clock
        oldest = min((o.stamp_ns for o in h.origin), default=h.stamp_ns) - off(h.hops[0].service, recv)
        e2e[stream].append((recv - oldest) / 1e6)
        to_rec[stream].append((recv - h.hops[-1].send_ns + off(h.hops[-1].service, recv)) / 1e6)
        chain = tuple(hop.service for hop in h.hops)
        if len(chain) > len(hop_names.get(stream, ())):  # e.g. robot states before any intent have one hop
            hop_names[stream] = chain
        actuator = off(h.hops[-1].service, recv)
        if msg.applied_ns and h.origin:
            applied[SEMG_TO_PROSTHESIS].append((msg.applied_ns - actuator - oldest) / 1e6)
        if msg.hand_applied_ns and h.origin:
            applied[SEMG_TO_FINGER].append((msg.hand_applied_ns - actuator - oldest) / 1e6)
        if msg.arm_applied_ns and msg.arm_command is not None and msg.arm_command.origin:
            cmd = msg.arm_command
            imu = min(o.stamp_ns for o in cmd.origin) - (off(cmd.hops[0].service, recv) if cmd.hops else 0)
            applied[IMU_TO_JOINT].append((msg.arm_applied_ns - actuator - imu) / 1e6)
        for i, hop in enumerate(h.hops):
            if i > 0:
                shift = off(hop.service, recv) - off(h.hops[i - 1].service, recv)
                transport[(stream, chain, i)].append((hop.recv_ns - h.hops[i - 1].send_ns - shift) / 1e6)
            if hop.send_ns >= 0:
                processing[(stream, chain, i)].append((hop.send_ns - hop.recv_ns) / 1e6)
    streams = {}
    for stream, names in sorted(hop_names.items()):
        hops = []
        for i, name in enumerate(names):
            entry: dict[str, Any] = {"service": name}
            if i > 0:
                entry["transport_ms"] = summary(transport[(stream, names, i)])
            entry["processing_ms"] = summary(processing[(stream, names, i)])
            hops.append(entry)
        streams[stream] = {
            "end_to_end_ms": summary(e2e[stream]),
            "to_recorder_ms": summary(to_rec[stream]),
            "hops": hops,
        }
    return {
        "file": str(path),
        "clock": off.note(),
        "clock_offsets_us": off.last_us(),
        "clock_offset_bounds_us": off.bounds_us(),
        "complete": reader.report.complete,
        "streams": streams,
        "actuation_ms": {k: summary(v) for k, v in applied.items()},
        "_samples": {s: e2e[s] for s in streams},
        "_actuation_samples": dict(applied),
    }


def format_table(result: dict[str, Any]) -> str:
    lines = [
        f"{result['file']}  ({result['clock']})",
        f"{'stream / hop':<44}{'p50':>9}{'p90':>9}{'p99':>9}{'max':>9}  ms",
    ]

    def row(label: str, st: dict) -> None:
        if st.get("n"):
            lines.append(
                f"{label:<44}{st['p50']:>9.3f}{st['p90']:>9.3f}{st['p99']:>9.3f}{st['max']:>9.3f}  n={st['n']}"
            )

    for stream, s in result["streams"].items():
        row(f"{stream}  end to end", s["end_to_end_ms"])
        for hop in s["hops"]:
            if "transport_ms" in hop:
                row(f"  → {hop['service']} transport", hop["transport_ms"])
            row(f"  {hop['service']} processing", hop["processing_ms"])
        row("  → recorder transport", s["to_recorder_ms"])
    for name, st in result.get("actuation_ms", {}).items():
        row(f"{name} (applied − origin)", st)
    return "\n".join(lines)


def save_histogram(result: dict[str, Any], path: str | Path) -> Path:
    from common.plots import figure, save

    samples = result.pop("_samples", {})
    n = max(len(samples), 1)
    fig, axes = figure(n, 1, size=(8, 2.6 * n))
    for ax, (stream, values) in zip(axes[:, 0], samples.items(), strict=False):
        ax.hist(values, bins=80, color="#3b6ea5")
        ax.set_title(f"{stream}: end-to-end latency (recorder receive − origin stamp)")
        ax.set_xlabel("ms")
        ax.set_ylabel("messages")
    return save(fig, path)
