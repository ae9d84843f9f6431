"""A fast front-to-back scan of an MCAP file's records, for reading our own recordings.

The `mcap` package's `StreamReader` parses every record field by field through a stream object
(several Python calls per field): on a 66 s recording (75 000 messages) one pass cost ~1.5 s of
CPU, and the `up` summary makes six. This scan reads each top-level record with one `read`,
unpacks fixed fields with one `struct` call, and skips the messages of channels the caller does
not want before building anything for them. It checks what `StreamReader(validate_crcs=True)`
checks: the magic at both ends, each chunk's CRC, the data section's CRC. `tests/test_mcap_io.py`
reads the same files with both and compares.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import BinaryIO

import zstandard

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC
U16_U16 = struct.Struct("<HH")
U16 = struct.Struct("<H")
U32 = struct.Struct("<I")
U64 = struct.Struct("<Q")

SCHEMA, CHANNEL, MESSAGE, CHUNK, METADATA, DATA_END, FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0C, 0x0F, 0x02


class McapScanError(ValueError):
    """The file is not MCAP, is cut short, or fails a CRC."""


@dataclass(frozen=True)
class ScannedSchema:
    id: int
    name: str
    encoding: str


@dataclass(frozen=True)
class ScannedChannel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class ScannedMetadata:
    name: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class ScannedMessage:
    channel: ScannedChannel
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


Scanned = ScannedSchema | ScannedChannel | ScannedMetadata | ScannedMessage


def _string(buf: bytes | memoryview, at: int) -> tuple[str, int]:
    (n,) = U32.unpack_from(buf, at)
    end = at + 4 + n
    if end > len(buf):
        raise McapScanError("a string runs past its record")
    return str(buf[at + 4 : end], "utf-8"), end


def _string_map(buf: bytes | memoryview, at: int) -> tuple[dict[str, str], int]:
    (n,) = U32.unpack_from(buf, at)
    at, end = at + 4, at + 4 + n
    out: dict[str, str] = {}
    while at < end:
        key, at = _string(buf, at)
        out[key], at = _string(buf, at)
    return out, at


def _channel(body: bytes | memoryview) -> ScannedChannel:
    cid, schema_id = U16_U16.unpack_from(body, 0)
    topic, at = _string(body, 4)
    encoding, at = _string(body, at)
    metadata, _ = _string_map(body, at)
    return ScannedChannel(cid, schema_id, topic, encoding, metadata)


def _schema(body: bytes | memoryview) -> ScannedSchema:
    (sid,) = U16.unpack_from(body, 0)
    name, at = _string(body, 2)
    encoding, _ = _string(body, at)
    return ScannedSchema(sid, name, encoding)


def _chunk_records(body: bytes) -> bytes:
    _start, _end, size, crc = CHUNK_HEAD.unpack_from(body, 0)
    compression, at = _string(body, CHUNK_HEAD.size)
    (n,) = U64.unpack_from(body, at)
    data = body[at + 8 : at + 8 + n]
    if compression == "zstd":
        try:
            data = zstandard.decompress(data, size)
        except zstandard.ZstdError as e:
            raise McapScanError(f"a chunk does not decompress: {e}") from e
    elif compression == "lz4":
        import lz4.frame  # only for files written by others with lz4 chunks

        data = lz4.frame.decompress(data)
    elif compression:
        raise McapScanError(f"unsupported chunk compression {compression!r}")
    if crc and zlib.crc32(data) != crc:
        raise McapScanError(f"chunk CRC mismatch: expected {crc}, calculated {zlib.crc32(data)}")
    return data


def scan(f: BinaryIO, wanted: Callable[[ScannedChannel], bool] | None = None) -> Iterator[Scanned]:
    """Every schema, channel, metadata and message record in file order (chunks opened), the
    messages of channels `wanted` refuses left out. Raises McapScanError where the file is not
    MCAP, is cut short (a recorder killed mid-run leaves no footer) or fails a CRC; EOF before the
    footer raises EOFError."""
    if f.read(8) != MAGIC:
        raise McapScanError("not an MCAP file (bad magic)")
    crc = zlib.crc32(MAGIC)
    channels: dict[int, ScannedChannel] = {}
    keep: dict[int, bool] = {}

    def on_channel(channel: ScannedChannel) -> ScannedChannel:
        channels[channel.id] = channel
        keep[channel.id] = wanted is None or wanted(channel)
        return channel

    def messages_in(buf: bytes) -> Iterator[Scanned]:
        at, end = 0, len(buf)
        head_size = RECORD_HEAD.size
        while at < end:
            opcode, length = RECORD_HEAD.unpack_from(buf, at)
            body_at = at + head_size
            at = body_at + length
            if at > end:
                raise McapScanError("a record runs past its chunk")
            if opcode == MESSAGE:
                cid, seq, log_time, publish_time = MESSAGE_HEAD.unpack_from(buf, body_at)
                kept = keep.get(cid)
                if kept is None:
                    raise McapScanError(f"message on unknown channel {cid}")
                if kept:
                    data = buf[body_at + MESSAGE_HEAD.size : at]
                    yield ScannedMessage(channels[cid], seq, log_time, publish_time, data)
            elif opcode == CHANNEL:
                yield on_channel(_channel(memoryview(buf)[body_at:at]))
            elif opcode == SCHEMA:
                yield _schema(memoryview(buf)[body_at:at])

    while True:
        head = f.read(RECORD_HEAD.size)
        if len(head) < RECORD_HEAD.size:
            raise EOFError("the file ends before its footer")
        opcode, length = RECORD_HEAD.unpack(head)
        body = f.read(length)
        if len(body) < length:
            raise EOFError("the file ends inside a record")
        if opcode == DATA_END:
            (expected,) = U32.unpack_from(body, 0)
            if expected and expected != crc:
                raise McapScanError(f"data section CRC mismatch: expected {expected}, calculated {crc}")
        else:
            crc = zlib.crc32(body, zlib.crc32(head, crc))
        if opcode == CHUNK:
            yield from messages_in(_chunk_records(body))
        elif opcode == MESSAGE:
            yield from messages_in(head + body)
        elif opcode == CHANNEL:
            yield on_channel(_channel(body))
        elif opcode == SCHEMA:
            yield _schema(body)
        elif opcode == METADATA:
            name, at = _string(body, 0)
            yield ScannedMetadata(name, _string_map(body, at)[0])
        elif opcode == FOOTER:
            if f.read(8) != MAGIC:
                raise McapScanError("bad magic after the footer")
            return
