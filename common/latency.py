"""Per-hop and end-to-end latency from the header traces in a recording (docs/architecture.md, "Messages").

For every recorded message: end to end = recorder receive time − oldest origin stamp; each hop
splits into transport (its receive − the previous hop's send) and processing (its send − its
receive). All stamps are CLOCK_MONOTONIC of one host; across hosts they need the offset estimate.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import msgspec

from common import keys, streams
from common.mcap_io import McapReader
from common.messages import Header
from common.stats import summary

SKIP_PREFIXES = ("health/", streams.CLOCK_OFFSETS.name)


class _HeaderOnly(msgspec.Struct):
    header: Header = msgspec.field(default_factory=Header)
    # RobotState: when the commands behind it were applied (end to end = applied − origin)
    hand_applied_ns: int = 0
    arm_applied_ns: int = 0
    arm_command: Header | None = None
    applied_ns: int = 0  # ProsthesisState: when the intent behind it was applied


_decoder = msgspec.json.Decoder(_HeaderOnly)


def clock_offsets(path: str | Path) -> tuple[dict[str, int], dict[str, int]]:
    """The last recorded offset (service clock − recorder clock) and round trip per service."""
    offsets: dict[str, int] = {}
    rtts: dict[str, int] = {}
    for m in McapReader(path).messages():
        if m.key.endswith("/" + streams.CLOCK_OFFSETS.name):
            msg = m.decode()
            offsets.update(msg.offset_ns)
            rtts.update(msg.rtt_ns)
    return offsets, rtts


def _clock_note(offsets: dict[str, int], rtts: dict[str, int]) -> str:
    if not offsets:
        return "CLOCK_MONOTONIC of one host (no clock offsets were recorded)"
    worst = max(abs(v) for v in offsets.values()) / 1e3
    spread = max(rtts.values()) / 2e3
    return (f"each host's CLOCK_MONOTONIC mapped to the recorder's by NTP-style offsets over ctl/*/clock "
            f"(largest |offset| {worst:.0f} µs, known to ± {spread:.0f} µs)")  # fmt: skip


def analyse(path: str | Path) -> dict[str, Any]:
    offsets, rtts = clock_offsets(path)
    off = offsets.get  # service clock − recorder clock; 0 for one host
    reader = McapReader(path)
    e2e: dict[str, list[float]] = defaultdict(list)
    to_rec: dict[str, list[float]] = defaultdict(list)
    hop_names: dict[str, tuple[str, ...]] = {}  # per stream, its longest chain of services
    transport: dict[tuple[str, tuple[str, ...], int], list[float]] = defaultdict(list)
    processing: dict[tuple[str, tuple[str, ...], int], list[float]] = defaultdict(list)
    applied: dict[str, list[float]] = defaultdict(list)
    for m in reader.messages():
        _, stream = keys.stream_of(m.key)
        if stream.startswith(SKIP_PREFIXES):
            continue
        msg = _decoder.decode(m.data)
        h = msg.header
        if not h.hops:
            continue
        recv = m.log_time_ns - reader.report.wall_minus_monotonic_ns
        # origins are in the source's clock (the first hop), the rest in each hop's own clock
        oldest = min((o.stamp_ns for o in h.origin), default=h.stamp_ns) - off(h.hops[0].service, 0)
        e2e[stream].append((recv - oldest) / 1e6)
        to_rec[stream].append((recv - h.hops[-1].send_ns + off(h.hops[-1].service, 0)) / 1e6)
        chain = tuple(hop.service for hop in h.hops)
        if len(chain) > len(hop_names.get(stream, ())):  # e.g. robot states before any intent have one hop
            hop_names[stream] = chain
        actuator = off(h.hops[-1].service, 0)
        if msg.applied_ns and h.origin:
            applied["sEMG → prosthesis actuation"].append((msg.applied_ns - actuator - oldest) / 1e6)
        if msg.hand_applied_ns and h.origin:
            applied["sEMG → finger actuation"].append((msg.hand_applied_ns - actuator - oldest) / 1e6)
        if msg.arm_applied_ns and msg.arm_command is not None and msg.arm_command.origin:
            cmd = msg.arm_command
            imu = min(o.stamp_ns for o in cmd.origin) - (off(cmd.hops[0].service, 0) if cmd.hops else 0)
            applied["IMU → arm joint actuation"].append((msg.arm_applied_ns - actuator - imu) / 1e6)
        for i, hop in enumerate(h.hops):
            if i > 0:
                shift = off(hop.service, 0) - off(h.hops[i - 1].service, 0)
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
        "clock": _clock_note(offsets, rtts),
        "clock_offsets_us": {k: v / 1e3 for k, v in offsets.items()},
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
