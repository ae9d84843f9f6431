"""MCAP files as myolink writes and reads them (docs/architecture.md, "Recording").

One channel per key, `json` message encoding, the msgspec JSON Schema of the message type
(top-level `"type": "object"`), zstd chunks flushed at least every `flush_interval_s` so that a
SIGKILLed recorder loses less than a second. Log times are Unix time (what viewers expect);
the monotonic offset is kept in the `myolink` metadata record so latency tools can go back.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
from mcap.writer import CompressionType, Writer

from common.clock import now_ns, wall_minus_monotonic_ns
from common.errors import UserError
from common.mcap_scan import ScannedChannel, ScannedMessage, ScannedMetadata, ScannedSchema, scan
from common.messages import json_schema
from common.streams import TYPES_BY_NAME

METADATA_NAME = "myolink"
PROFILE = "myolink"


class McapWriter:
    """Appends messages to an MCAP file, flushing a chunk at least every `flush_interval_s`."""

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = 0.5,
        chunk_size: int = 512 * 1024,
        info: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115  (closed in close())
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="myolink")
        self.wall_offset_ns = wall_minus_monotonic_ns()
        meta = {"wall_minus_monotonic_ns": str(self.wall_offset_ns), "clock": "CLOCK_MONOTONIC"}
        meta.update(info or {})
        self._writer.add_metadata(METADATA_NAME, meta)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._derived_seq: dict[int, int] = {}
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush_ns = now_ns()
        self.count = 0
        self._closed = False

    def _channel_id(self, key: str, type_name: str) -> int:
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        sid = self._schemas.get(type_name)
        if sid is None:
            msg_type = TYPES_BY_NAME[type_name]
            sid = self._writer.register_schema(
                name=type_name, encoding="jsonschema", data=json.dumps(json_schema(msg_type)).encode()
            )
            self._schemas[type_name] = sid
        cid = self._writer.register_channel(
            topic=key, message_encoding="json", schema_id=sid, metadata={"type": type_name}
        )
        self._channels[key] = cid
        return cid

    def write(
        self, key: str, type_name: str, json_data: bytes, recv_ns: int, stamp_ns: int, seq: int
    ) -> None:
        """`recv_ns`/`stamp_ns` are monotonic; they are stored as Unix times."""
        cid = self._channel_id(key, type_name)
        self._writer.add_message(
            channel_id=cid,
            log_time=recv_ns + self.wall_offset_ns,
            publish_time=stamp_ns + self.wall_offset_ns,
            data=json_data,
            sequence=seq & 0xFFFFFFFF,
        )
        self.count += 1

    def write_derived(self, topic: str, schema, data: bytes, recv_ns: int) -> None:
        """A viewer channel (common/viewer.py: a ChannelSchema and its payload), marked `derived`
        so that our readers pass it by; numbered per channel like any other."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema.name)
            if sid is None:
                sid = self._schemas[schema.name] = self._writer.register_schema(
                    name=schema.name, encoding=schema.schema_encoding, data=schema.data
                )
            cid = self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=schema.encoding, schema_id=sid, metadata={"derived": "view"}
            )
        seq = self._derived_seq.get(cid, 0)
        self._derived_seq[cid] = seq + 1
        t = recv_ns + self.wall_offset_ns
        self._writer.add_message(
            channel_id=cid, log_time=t, publish_time=t, data=data, sequence=seq & 0xFFFFFFFF
        )
        self.count += 1

    def maybe_flush(self, now: int | None = None) -> None:
        now = now_ns() if now is None else now
        if now - self._last_flush_ns >= self._flush_interval_ns:
            self._writer.flush()
            self._last_flush_ns = now

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._file.close()


@dataclass
class RecordedMessage:
    key: str
    type_name: str
    data: bytes  # JSON
    log_time_ns: int  # Unix time the recorder received it
    publish_time_ns: int  # Unix time of the source stamp
    sequence: int

    def decode(self):
        return msgspec.json.decode(self.data, type=TYPES_BY_NAME[self.type_name])


@dataclass
class ChannelStats:
    count: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    lost: int = 0  # holes in the sequence numbers
    duplicates: int = 0
    restarts: int = 0  # the publisher restarted (sequence went back to a lower number)

    def see(self, seq: int) -> int:
        """Count one message by its sequence number; returns the holes it reveals (lost messages)."""
        self.count += 1
        holes = 0
        if self.last_seq is None:
            self.first_seq = seq
        elif seq == self.last_seq:
            self.duplicates += 1
        elif seq < self.last_seq:
            self.restarts += 1
        else:
            holes = seq - self.last_seq - 1
            self.lost += holes
        self.last_seq = seq
        return holes


@dataclass
class McapReport:
    path: str
    messages: int = 0
    complete: bool = False  # the file ended with its footer (a recorder killed mid-run leaves none)
    error: str = ""  # why reading stopped early (truncation, CRC mismatch, bad record)
    wall_minus_monotonic_ns: int = 0
    metadata: dict[str, str] = field(default_factory=dict)
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None
    channels: dict[str, ChannelStats] = field(default_factory=dict)

    @property
    def lost(self) -> int:
        return sum(c.lost for c in self.channels.values())


def of_streams(*names: str) -> Callable[[str], bool]:
    """For `McapReader.messages(only=...)`: the keys (`myolink/<rig>/<stream>`) of these streams."""
    wanted = frozenset(names)
    return lambda key: key.split("/", 2)[-1] in wanted


class McapReader:
    """Reads a myolink MCAP front to back, validating CRCs, tolerating a truncated tail."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise UserError(f"{self.path}: no such recording")
        self.report = McapReport(path=str(self.path))

    def messages(
        self, *, derived: bool = False, only: Callable[[str], bool] | None = None
    ) -> Iterator[RecordedMessage]:
        """Every message in order; the viewer channels (common/viewer.py) only with `derived`;
        with `only`, the messages of the topics (keys) it accepts, the others skipped unread (and
        not counted in `report`), which makes a pass that wants a few streams several times cheaper."""
        schemas: dict[int, ScannedSchema] = {}
        rep = self.report

        def wanted(channel: ScannedChannel) -> bool:
            return (derived or not channel.metadata.get("derived")) and (only is None or only(channel.topic))

        with open(self.path, "rb") as f:
            try:
                for record in scan(f, wanted):
                    if type(record) is ScannedMessage:
                        ch = record.channel
                        schema = schemas.get(ch.schema_id)
                        self._count(ch.topic, record)
                        yield RecordedMessage(
                            ch.topic,
                            ch.metadata.get("type") or (schema.name if schema else ""),
                            record.data,
                            record.log_time,
                            record.publish_time,
                            record.sequence,
                        )
                    elif type(record) is ScannedSchema:
                        schemas[record.id] = record
                    elif type(record) is ScannedMetadata and record.name == METADATA_NAME:
                        rep.metadata = dict(record.metadata)
                        rep.wall_minus_monotonic_ns = int(record.metadata.get("wall_minus_monotonic_ns", 0))
                rep.complete = True
            except (EOFError, ValueError, OSError) as e:
                rep.error = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__

    def _count(self, topic: str, record: ScannedMessage) -> None:
        rep = self.report
        rep.messages += 1
        if rep.first_log_time_ns is None:
            rep.first_log_time_ns = record.log_time
        rep.last_log_time_ns = record.log_time
        rep.channels.setdefault(topic, ChannelStats()).see(record.sequence)


def verify(path: str | Path) -> McapReport:
    """Read every record (CRCs checked) and count messages and sequence holes per channel."""
    reader = McapReader(path)
    for _ in reader.messages(derived=True):
        pass
    return reader.report
