from __future__ import annotations

import msgspec
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.messages import (
    BadMessage,
    CorruptFrame,
    EmgBlock,
    Header,
    Hop,
    ImuFrame,
    ImuReading,
    ImuSample,
    NDArray,
    Origin,
    encode,
    frame,
    json_schema,
    unframe,
)
from common.streams import ALL_TYPES, any_decoder


@given(st.integers(1, 60), st.integers(1, 16), st.sampled_from(["<f4", "<f8", "<i2"]))
def test_ndarray_round_trip_is_bit_identical(n, c, dtype):
    a = (np.random.default_rng(n * c).standard_normal((n, c)) * 100).astype(dtype)
    back = any_decoder.decode(
        unframe(encode(EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(a))))
    ).array()
    assert back.dtype == a.dtype and back.tobytes() == a.tobytes()


def test_ndarray_with_wrong_byte_count_is_refused():
    bad = NDArray(data=b"\x00" * 10, dtype="<f4", shape=[2, 2])
    with pytest.raises(ValueError, match="needs 16 bytes"):
        bad.to_numpy()
    with pytest.raises(BadMessage):
        EmgBlock(rate_hz=1000.0, samples=bad).check()


def test_emg_block_with_nan_fails_its_check():
    a = np.zeros((5, 4), np.float32)
    a[2, 1] = np.nan
    with pytest.raises(BadMessage, match="NaN"):
        EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(a)).check()


def test_non_unit_quaternion_is_rejected():
    with pytest.raises(BadMessage, match="unit"):
        ImuSample(segment="hand", quat_wxyz=[1.0, 1.0, 0.0, 0.0]).check()
    ImuSample(segment="hand", quat_wxyz=[1.0, 0.0, 0.0, 0.0]).check()


UNIT = [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (ImuReading(segment="hand", quat_wxyz=[float("nan"), 0.0, 0.0, 1.0]), "non-finite"),
        (ImuReading(segment="hand", quat_wxyz=[1.0, 1.0, 0.0, 0.0]), "unit"),
        (ImuReading(segment="hand", quat_wxyz=[1.0, 0.0, 0.0]), "4 values"),
        (ImuReading(segment="hand", quat_wxyz=UNIT, gyro_rad_s=[0.0, float("inf"), 0.0]), "gyro_rad_s"),
        (ImuReading(segment="hand", quat_wxyz=UNIT, acc_m_s2=[0.0, 9.8]), "acc_m_s2"),
        (ImuReading(segment="foot", quat_wxyz=UNIT), "unknown segment"),
        (ImuReading(segment="torso", quat_wxyz=UNIT), "twice"),
    ],
)
def test_an_imu_frame_is_refused_for_any_bad_part(bad, match):
    good = [
        ImuReading(segment=s, quat_wxyz=UNIT, gyro_rad_s=[0.0] * 3) for s in ("torso", "upper_arm", "forearm")
    ]
    ImuFrame(readings=good).check()
    frame = any_decoder.decode(unframe(encode(ImuFrame(header=Header(stamp_ns=5), readings=[*good, bad]))))
    with pytest.raises(BadMessage, match=match):
        frame.check()
    with pytest.raises(BadMessage, match="at least one"):
        ImuFrame(readings=[]).check()


def test_derived_header_keeps_newest_origin_per_stream_and_continues_the_trace():
    a = Header(
        seq=1,
        stamp_ns=100,
        origin=[Origin("sensors/emg", 1, 100)],
        hops=[Hop("acq", 100, 110), Hop("ht", 120)],
    )
    b = Header(
        seq=2,
        stamp_ns=200,
        origin=[Origin("sensors/emg", 2, 200)],
        hops=[Hop("acq", 200, 210), Hop("ht", 220)],
    )
    d = Header.derived_from(a, b)
    assert [o.seq for o in d.origin] == [2]
    assert [h.service for h in d.hops] == ["acq", "ht"] and d.hops[-1].recv_ns == 220
    single = Header.derived_from(a)
    # the copy made in C holds what a Header built field by field holds, and a fresh seq
    assert single == Header(
        stamp_ns=100, origin=[Origin("sensors/emg", 1, 100)], hops=[Hop("acq", 100, 110), Hop("ht", 120)]
    )
    assert Header.derived_from(a, stamp_ns=150).stamp_ns == 150 and Header.derived_from(Header()) == Header()
    single.hops[-1].send_ns = 999
    single.hops.append(Hop("robot", 130))
    single.origin.append(Origin("sensors/imu/hand", 1, 90))
    assert a.hops[-1].send_ns == -1, "deriving must not mutate the input's trace"
    assert len(a.hops) == 2 and len(a.origin) == 1, "nor share its lists"


def test_old_recordings_without_new_fields_still_decode():
    """Schema evolution: a payload written before `flags` and `units` existed decodes with defaults."""
    old = {"type": "EmgBlock", "rate_hz": 1000.0, "samples": {"data": b"", "dtype": "<f4", "shape": [0, 4]}}
    msg = any_decoder.decode(msgspec.msgpack.encode(old))
    assert msg.units == "mV" and msg.flags == [] and msg.version == 1


@pytest.mark.parametrize("msg_type", ALL_TYPES, ids=lambda t: t.__name__)
def test_json_schema_is_a_top_level_object_for_foxglove(msg_type):
    schema = json_schema(msg_type)
    assert schema["type"] == "object"
    assert "$ref" not in schema
    assert schema["properties"]["type"]["enum"] == [msg_type.__name__]


def test_unframe_refuses_every_single_bit_flip_and_a_wrong_crc():
    """The residue check (common/messages/__init__.py) against the CRC it stands for."""
    body = msgspec.msgpack.encode(
        EmgBlock(rate_hz=1e3, samples=NDArray.from_numpy(np.ones((3, 2), np.float32)))
    )
    payload = frame(body)
    assert unframe(payload) == body
    for i in range(len(payload) * 8):
        damaged = bytearray(payload)
        damaged[i // 8] ^= 1 << (i % 8)
        with pytest.raises(CorruptFrame):
            unframe(bytes(damaged))
    for bad in (b"", b"\x00\x00\x00\x00", body + b"\x00\x00\x00\x00"):
        with pytest.raises(CorruptFrame):
            unframe(bad)
