"""Our MCAP writer against the `mcap` package's Writer: the same bytes for the same records, and a
file the package's indexed reader opens through its summary."""

from __future__ import annotations

import io
import json
import random

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from common.mcap_io import METADATA_NAME, PROFILE, McapWriter
from common.messages import json_schema
from common.streams import TYPES_BY_NAME
from common.viewer import ChannelSchema

VIEW = ChannelSchema("myolink.EmgRms", "{}", b'{"type": "object"}', "json", "jsonschema")


def feed(n: int = 4000, seed: int = 7) -> list[tuple]:
    """Messages on three keys of two types and one viewer channel, receive times a little out of
    order (two zenoh threads), sequence numbers past 2**32, a flush a third of the way in."""
    rng = random.Random(seed)
    keys = [("myolink/r/sensors/imu/hand", "ImuSample"), ("myolink/r/sensors/imu/torso", "ImuSample"),
            ("myolink/r/hand/intent", "HandIntent")]  # fmt: skip
    out = []
    for i in range(n):
        key, type_name = keys[rng.randrange(3)]
        recv_ns = 10_000_000 + i * 1000 + rng.randrange(-3000, 3000)
        data = json.dumps({"i": i, "pad": "x" * rng.randrange(300)}).encode()
        out.append(("msg", key, type_name, data, recv_ns, recv_ns - rng.randrange(10**6), 2**32 - 50 + i))
        if i % 5 == 0:
            out.append(("view", "myolink/r/view/emg", VIEW, data[:40], recv_ns))
        if i == n // 3:
            out.append(("flush",))
    return out


def ours(path, records: list[tuple], **options) -> McapWriter:
    w = McapWriter(path, chunk_size=16 * 1024, info={"rig": "r"}, **options)
    for r in records:
        if r[0] == "msg":
            w.write(*r[1:])
        elif r[0] == "view":
            w.write_derived(*r[1:])
        else:
            w.maybe_flush(2**62)
    w.close()
    return w


def the_package_s(records: list[tuple], wall_offset_ns: int) -> bytes:
    """The same records through `mcap.writer.Writer`, as the recorder wrote them before."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=16 * 1024, compression=CompressionType.ZSTD)
    w.start(profile=PROFILE, library="myolink")
    w.add_metadata(METADATA_NAME, {"wall_minus_monotonic_ns": str(wall_offset_ns), "clock": "CLOCK_MONOTONIC",
                                   "rig": "r"})  # fmt: skip
    schemas, channels, view_seq = {}, {}, 0
    for r in records:
        if r[0] == "msg":
            _, key, type_name, data, recv_ns, stamp_ns, seq = r
            if key not in channels:
                if type_name not in schemas:
                    schema = json.dumps(json_schema(TYPES_BY_NAME[type_name])).encode()
                    schemas[type_name] = w.register_schema(name=type_name, encoding="jsonschema", data=schema)
                channels[key] = w.register_channel(topic=key, message_encoding="json", schema_id=schemas[type_name],
                                                   metadata={"type": type_name})  # fmt: skip
            w.add_message(channel_id=channels[key], log_time=recv_ns + wall_offset_ns, data=data,
                          publish_time=stamp_ns + wall_offset_ns, sequence=seq & 0xFFFFFFFF)  # fmt: skip
        elif r[0] == "view":
            _, topic, schema, data, recv_ns = r
            if topic not in channels:
                sid = w.register_schema(name=schema.name, encoding=schema.schema_encoding, data=schema.data)
                channels[topic] = w.register_channel(topic=topic, message_encoding=schema.encoding, schema_id=sid,
                                                     metadata={"derived": "view"})  # fmt: skip
            t = recv_ns + wall_offset_ns
            w.add_message(
                channel_id=channels[topic], log_time=t, publish_time=t, data=data, sequence=view_seq
            )
            view_seq += 1
        else:
            w.flush()
    w.finish()
    return buf.getvalue()


def test_the_writer_writes_the_bytes_the_mcap_package_s_writer_writes(tmp_path):
    records = feed()
    w = ours(tmp_path / "ours.mcap", records, compression_level=3)  # zstandard's default, as the package
    data = (tmp_path / "ours.mcap").read_bytes()
    assert data.count(b"zstd") > 20  # several chunks, or the comparison proves little
    assert data == the_package_s(records, w.wall_offset_ns)


def test_a_faster_compression_level_keeps_every_message_and_the_summary(tmp_path):
    records = feed(1500)
    ours(tmp_path / "fast.mcap", records, compression_level=1)
    with open(tmp_path / "fast.mcap", "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        got = [(c.topic, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    expected = [
        (r[1], r[-1] & 0xFFFFFFFF if r[0] == "msg" else None, r[3]) for r in records if r[0] != "flush"
    ]
    assert stats.message_count == len(expected) == len(got)
    assert [(t, d) for t, _, d in got] == [(t, d) for t, _, d in expected]
    assert got[0][1] == 2**32 - 50  # the sequence past 2**32, wrapped as the spec's uint32 holds it
