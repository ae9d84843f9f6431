"""MCAP files as myolink writes and reads them (docs/architecture.md, "Recording").

One channel per key, `json` message encoding, the msgspec JSON Schema of the message type
(top-level `"type": "object"`), zstd chunks flushed at least every `flush_interval_s` so that a
SIGKILLed recorder loses less than a second. Log times are Unix time (what viewers expect);
the monotonic offset is kept in the `myolink` metadata record so latency tools can go back.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from common.clock import now_ns, wall_minus_monotonic_ns
from common.errors import UserError
from common.mcap_scan import MAGIC, ScannedChannel, ScannedMessage, ScannedMetadata, ScannedSchema, scan
from common.messages import json_schema
from common.streams import TYPES_BY_NAME

METADATA_NAME = "myolink"
PROFILE = "myolink"


# zstd level 1 took ~30 % less of the recorder's write CPU than 3 (the mcap package's default) and
# left a 66 s recording ~1.5 % smaller (docs/results.md, 2026-12-18 evening)
DEFAULT_ZSTD_LEVEL = 1
MESSAGE_RECORD_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish time
MESSAGE_FIELDS_SIZE = 22  # a Message record's length without its data


def _record(record: McapRecord) -> bytes:
    """One record as the `mcap` package serialises it (for the records written once per chunk or
    once per file)."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _message_index(channel_id: int, entries: list[int]) -> bytes:
    """A MessageIndex record from a flat [log_time, offset, log_time, offset, ...] list."""
    n = len(entries)
    return struct.pack(f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n, *entries)


class McapWriter:
    """Appends messages to an MCAP file, flushing a chunk at least every `flush_interval_s`.

    The records are the ones the `mcap` package's Writer writes, in the same order (schemas and
    channels inside the chunk of their first message, a message index per channel after each
    chunk, a summary with statistics and chunk, metadata and attachment indexes, CRCs on): with
    `compression_level=3` the file is the same bytes (tests/test_mcap_io.py compares them).
    What differs is the per-message path: a Message record is one `struct` pack appended to the
    open chunk's buffer, and its index entry two list appends, where the package's Writer makes a
    dataclass and several calls per field (~60 % of the recorder's write CPU on a live run).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = 0.5,
        chunk_size: int = 512 * 1024,
        compression_level: int = DEFAULT_ZSTD_LEVEL,
        info: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115  (closed in close())
        self._chunk_size = chunk_size
        self._zstd = zstandard.ZstdCompressor(level=compression_level)
        self._chunk = bytearray()  # the open chunk's uncompressed records
        self._chunk_index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...] in the chunk
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._chunk_messages = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._channel_counts: dict[int, int] = {}  # in the order of each channel's first message
        self._start_ns = self._end_ns = 0
        self.count = 0
        self._file.write(MAGIC)
        self._file.write(_record(Header(profile=PROFILE, library="myolink")))
        self.wall_offset_ns = wall_minus_monotonic_ns()
        meta = {"wall_minus_monotonic_ns": str(self.wall_offset_ns), "clock": "CLOCK_MONOTONIC"}
        meta.update(info or {})
        self._add_metadata(METADATA_NAME, meta)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._derived_seq: dict[int, int] = {}
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush_ns = now_ns()
        self._closed = False

    def _add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._file.tell(), length=len(record), name=name))
        self._file.write(record)

    def _register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schema_records) + 1
        record = _record(Schema(id=schema_id, data=data, encoding=encoding, name=name))
        self._schema_records.append(record)
        self._chunk += record
        return schema_id

    def _register_channel(self, topic: str, encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel_id = len(self._channel_records) + 1
        record = _record(Channel(id=channel_id, topic=topic, message_encoding=encoding,
                                 schema_id=schema_id, metadata=metadata))  # fmt: skip
        self._channel_records.append(record)
        self._chunk += record
        return channel_id

    def _channel_id(self, key: str, type_name: str) -> int:
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        sid = self._schemas.get(type_name)
        if sid is None:
            msg_type = TYPES_BY_NAME[type_name]
            sid = self._register_schema(type_name, "jsonschema", json.dumps(json_schema(msg_type)).encode())
            self._schemas[type_name] = sid
        cid = self._register_channel(key, "json", sid, {"type": type_name})
        self._channels[key] = cid
        return cid

    def _add(self, cid: int, log_ns: int, publish_ns: int, data: bytes, seq: int) -> None:
        """One Message record into the open chunk, indexed, counted."""
        chunk = self._chunk
        entries = self._chunk_index.get(cid)
        if entries is None:
            entries = self._chunk_index[cid] = []
        entries.append(log_ns)
        entries.append(len(chunk))
        chunk += MESSAGE_RECORD_HEAD.pack(
            Opcode.MESSAGE, MESSAGE_FIELDS_SIZE + len(data), cid, seq, log_ns, publish_ns
        )
        chunk += data
        if self._chunk_messages:
            if log_ns < self._chunk_start_ns:
                self._chunk_start_ns = log_ns
            elif log_ns > self._chunk_end_ns:
                self._chunk_end_ns = log_ns
        else:
            self._chunk_start_ns = self._chunk_end_ns = log_ns
        self._chunk_messages += 1
        counts = self._channel_counts
        counts[cid] = counts.get(cid, 0) + 1
        if self.count:
            if log_ns < self._start_ns:
                self._start_ns = log_ns
            elif log_ns > self._end_ns:
                self._end_ns = log_ns
        else:
            self._start_ns = self._end_ns = log_ns
        self.count += 1
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def write(
        self, key: str, type_name: str, json_data: bytes, recv_ns: int, stamp_ns: int, seq: int
    ) -> None:
        """`recv_ns`/`stamp_ns` are monotonic; they are stored as Unix times."""
        cid = self._channels.get(key) or self._channel_id(key, type_name)
        wall = self.wall_offset_ns
        self._add(cid, recv_ns + wall, stamp_ns + wall, json_data, seq & 0xFFFFFFFF)

    def write_derived(self, topic: str, schema, data: bytes, recv_ns: int) -> None:
        """A viewer channel (common/viewer.py: a ChannelSchema and its payload), marked `derived`
        so that our readers pass it by; numbered per channel like any other."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema.name)
            if sid is None:
                sid = self._schemas[schema.name] = self._register_schema(
                    schema.name, schema.schema_encoding, schema.data
                )
            cid = self._channels[topic] = self._register_channel(
                topic, schema.encoding, sid, {"derived": "view"}
            )
        seq = self._derived_seq.get(cid, 0)
        self._derived_seq[cid] = seq + 1
        t = recv_ns + self.wall_offset_ns
        self._add(cid, t, t, data, seq & 0xFFFFFFFF)

    def _finish_chunk(self) -> None:
        """The open chunk, compressed, then its message indexes (nothing if it holds no message)."""
        if not self._chunk_messages:
            return
        data = bytes(self._chunk)
        compressed = self._zstd.compress(data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=self._chunk_start_ns,
                      message_end_time=self._chunk_end_ns, uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))  # fmt: skip
        chunk_record = _record(chunk)
        chunk_start = self._file.tell()
        self._file.write(chunk_record)
        index_start = chunk_start + len(chunk_record)
        offsets, indexes = {}, []
        for cid, entries in self._chunk_index.items():
            offsets[cid] = index_start + sum(map(len, indexes))
            indexes.append(_message_index(cid, entries))
        self._file.write(b"".join(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=chunk_start, chunk_length=len(chunk_record), message_index_offsets=offsets,
            message_index_length=sum(map(len, indexes)), compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(data),
        ))  # fmt: skip
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_messages = 0

    def maybe_flush(self, now: int | None = None) -> None:
        now = now_ns() if now is None else now
        if now - self._last_flush_ns >= self._flush_interval_ns:
            self._finish_chunk()
            self._file.flush()
            self._last_flush_ns = now

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._finish_chunk()
        self._file.write(_record(DataEnd(data_section_crc=0)))
        summary_start = self._file.tell()
        stats = Statistics(
            attachment_count=0, channel_count=len(self._channel_records),
            channel_message_counts=self._channel_counts, chunk_count=len(self._chunk_indexes),
            message_count=self.count, message_end_time=self._end_ns, message_start_time=self._start_ns,
            metadata_count=len(self._metadata_indexes), schema_count=len(self._schema_records),
        )  # fmt: skip
        groups = [
            (Opcode.SCHEMA, self._schema_records),
            (Opcode.CHANNEL, self._channel_records),
            (Opcode.STATISTICS, [_record(stats)]),
            (Opcode.CHUNK_INDEX, [_record(i) for i in self._chunk_indexes]),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, [_record(i) for i in self._metadata_indexes]),
        ]
        summary, offsets = bytearray(), []
        for opcode, records in groups:
            group = b"".join(records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                         group_length=len(group)))  # fmt: skip
            summary += group
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(offset)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                         zlib.crc32(summary))  # fmt: skip
        self._file.write(summary)
        self._file.write(_record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                                        summary_crc=crc)))  # fmt: skip
        self._file.write(MAGIC)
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
