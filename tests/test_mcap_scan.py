"""Our MCAP scan against the `mcap` package's own reader, on files its writer made: the same
messages, and the same refusals of a truncated or corrupted file."""

from __future__ import annotations

import io

import pytest
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from common.mcap_io import McapReader, of_streams
from common.mcap_scan import McapScanError, ScannedMessage, scan


def reference_messages(data: bytes) -> list[tuple]:
    channels, out = {}, []
    for r in StreamReader(io.BytesIO(data), validate_crcs=True).records:
        if isinstance(r, Channel):
            channels[r.id] = r
        elif isinstance(r, Message):
            out.append((channels[r.channel_id].topic, r.sequence, r.log_time, r.publish_time, bytes(r.data)))
    return out


def ours(data: bytes, wanted=None) -> list[tuple]:
    return [(r.channel.topic, r.sequence, r.log_time, r.publish_time, bytes(r.data))
            for r in scan(io.BytesIO(data), wanted) if isinstance(r, ScannedMessage)]  # fmt: skip


def written(compression: CompressionType, chunk_size: int, n: int = 3000) -> bytes:
    """Two channels, messages of varying size, a metadata record, several chunks (or none)."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size, compression=compression, use_chunking=chunk_size > 0)
    w.start(profile="x", library="test")
    sid = w.register_schema(name="T", encoding="jsonschema", data=b"{}")
    a = w.register_channel(
        topic="myolink/r/a", message_encoding="json", schema_id=sid, metadata={"type": "T"}
    )
    b = w.register_channel(topic="myolink/r/b/x", message_encoding="json", schema_id=sid)
    w.add_metadata("meta", {"k": "v"})
    for i in range(n):
        w.add_message(channel_id=a if i % 3 else b, log_time=1_000 + i, publish_time=900 + i,
                      data=b'{"i": %d, "pad": "%s"}' % (i, b"x" * (i % 97)), sequence=i)  # fmt: skip
    w.finish()
    return buf.getvalue()


@pytest.mark.parametrize(
    ("compression", "chunk_size"),
    [
        (CompressionType.ZSTD, 4096),
        (CompressionType.ZSTD, 512 * 1024),
        (CompressionType.NONE, 4096),
        (CompressionType.NONE, 0),
    ],
    ids=["zstd-many-chunks", "zstd-one-chunk", "plain-chunks", "unchunked"],
)
def test_the_scan_reads_what_the_mcap_package_reads(compression, chunk_size):
    data = written(compression, chunk_size)
    assert ours(data) == reference_messages(data)
    only_b = [m for m in reference_messages(data) if m[0] == "myolink/r/b/x"]
    assert ours(data, lambda ch: ch.topic == "myolink/r/b/x") == only_b
    assert len(only_b) == 1000


def test_a_reader_pass_over_a_few_streams_counts_and_yields_only_them(tmp_path):
    path = tmp_path / "r.mcap"
    path.write_bytes(written(CompressionType.ZSTD, 4096))
    reader = McapReader(path)
    got = [m.sequence for m in reader.messages(only=of_streams("b/x"))]
    assert got == list(range(0, 3000, 3)) and reader.report.complete
    assert set(reader.report.channels) == {"myolink/r/b/x"}
    assert reader.report.metadata == {} and reader.report.messages == 1000


def test_a_truncated_file_ends_the_scan_as_the_mcap_package_does():
    data = written(CompressionType.ZSTD, 4096)
    cut = data[: len(data) * 2 // 3]
    with pytest.raises(EOFError):
        list(scan(io.BytesIO(cut)))
    with pytest.raises(McapError):  # the package's EndOfFile
        list(StreamReader(io.BytesIO(cut), validate_crcs=True).records)
    # what was read before the cut is the package's too
    partial = []
    with pytest.raises(EOFError):
        for r in scan(io.BytesIO(cut)):
            if isinstance(r, ScannedMessage):
                partial.append(r.sequence)
    assert 0 < len(partial) < 3000 and partial == sorted(partial)


def test_a_flipped_byte_in_a_chunk_fails_its_crc():
    data = bytearray(written(CompressionType.NONE, 4096))
    at = data.index(b'"i": 1500')
    data[at + 1] ^= 0x01
    with pytest.raises(McapScanError, match="CRC"):
        list(scan(io.BytesIO(bytes(data))))


def test_not_an_mcap_file_is_refused():
    with pytest.raises(McapScanError, match="magic"):
        list(scan(io.BytesIO(b"PK\x03\x04" + b"\0" * 100)))
