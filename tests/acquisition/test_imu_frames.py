"""Acquisition sends every segment's IMU of one instant as one `sensors/imus` frame by default,
the four `sensors/imu/<segment>` streams with `imu_frames = false`, and replays a recording in
the configured form whichever it holds."""

from __future__ import annotations

import itertools

import msgspec
import pytest

from common import keys, streams
from common.arm_model import SEGMENTS
from common.mcap_io import McapWriter
from common.messages import Header, ImuFrame, ImuSample
from common.testing import FakeBus, run_steps
from services.acquisition.config import AcquisitionConfig
from services.acquisition.imu_frames import ImuFrameJoiner, split
from services.acquisition.service import AcquisitionService
from services.acquisition.sources import McapSource, SyntheticSource

T0 = 1_000_000_000
MS = 1_000_000


def imu_out(imu_frames: bool, seconds: float = 0.5) -> list[tuple[streams.Stream, ImuFrame | ImuSample]]:
    src = SyntheticSource(AcquisitionConfig(imu_frames=imu_frames))
    src.start(T0)
    out = []
    for ms in range(0, round(seconds * 1000), 5):
        out += [(s, m) for s, m in src.due(T0 + ms * MS) if isinstance(m, ImuFrame | ImuSample)]
    return out


def test_frames_by_default_carry_what_the_four_streams_carry():
    framed, per_segment = imu_out(True), imu_out(False)
    assert {s for s, _ in framed} == {streams.IMU_FRAME}
    assert len(per_segment) == 4 * len(framed) == 4 * 50
    for k, (_, frame) in enumerate(framed):
        frame.check()
        samples = [m for _, m in per_segment[4 * k : 4 * k + 4]]
        assert [r.segment for r in frame.readings] == [m.segment for m in samples] == list(SEGMENTS)
        assert [s for s, _ in per_segment[4 * k : 4 * k + 4]] == [streams.IMU.at(seg) for seg in SEGMENTS]
        assert frame.samples() == [msgspec.structs.replace(m, header=frame.header) for m in samples]
        assert {m.header.stamp_ns for m in samples} == {frame.header.stamp_ns}
    # each per-segment message has a header of its own: the bus numbers and traces each
    assert len({id(m.header) for _, m in per_segment}) == len(per_segment)


@pytest.mark.parametrize("imu_frames", [True, False])
def test_the_service_counts_the_imu_rate_either_way(imu_frames):
    bus = FakeBus(service="acquisition")
    svc = AcquisitionService(AcquisitionConfig(wait_for_subscriber_s=0, imu_frames=imu_frames), bus)
    svc.start()
    bus.clock.ns = svc.t0_ns
    run_steps(svc, 1.0)
    frames = bus.published(streams.IMU_FRAME)
    hands = bus.published(streams.IMU.at("hand"))
    assert (len(frames), len(hands)) == ((100, 0) if imu_frames else (0, 100))
    assert svc.imu_samples == 400, "imu_rate_hz counts segment samples / 4, either way"


def _sample(stamp: int, segment: str) -> ImuSample:
    return ImuSample(header=Header(stamp_ns=stamp), segment=segment, quat_wxyz=[1.0, 0.0, 0.0, 0.0])


def test_the_joiner_sends_a_frame_when_every_segment_is_in_or_the_instant_is_over():
    j = ImuFrameJoiner(SEGMENTS)
    assert [j.add(_sample(10, s)) for s in SEGMENTS[:3]] == [[], [], []]
    (whole,) = j.add(_sample(10, "hand"))
    assert whole.header.stamp_ns == 10 and [r.segment for r in whole.readings] == list(SEGMENTS)
    j.add(_sample(20, "torso"))
    j.add(_sample(20, "hand"))
    (partial,) = j.add(_sample(30, "torso"))  # the forearm and upper arm never came for 20
    assert partial.header.stamp_ns == 20 and [r.segment for r in partial.readings] == ["torso", "hand"]
    (again,) = j.add(_sample(30, "torso"))  # a segment twice: a new instant with the same stamp
    assert [r.segment for r in again.readings] == ["torso"]
    (last,) = j.flush()
    assert last.header.stamp_ns == 30 and j.flush() == []
    assert [m.segment for m in split(whole)] == list(SEGMENTS)


def _record(path, messages: list[tuple[str, ImuFrame | ImuSample]]) -> None:
    w = McapWriter(path, info={"rig": "test"})
    for i, (name, msg) in enumerate(messages):
        t = msg.header.stamp_ns + 100_000 + i * 1000  # received a little later, in order
        w.write(
            keys.key("test", name), type(msg).__name__, msgspec.json.encode(msg), t, msg.header.stamp_ns, i
        )
    w.close()


def _replay(path, imu_frames: bool) -> list[tuple[str, object]]:
    src = McapSource(AcquisitionConfig(source="mcap", mcap=str(path), loop=False, imu_frames=imu_frames))
    src.start(T0)
    out = []
    for ms in range(0, 200, 5):
        for stream, msg in src.due(T0 + ms * MS):
            decoded = streams.any_decoder.decode(msg[:-4]) if isinstance(msg, bytes) else msg
            out.append((stream.name, decoded))
    assert src.finished
    return out


def test_a_per_segment_recording_replays_as_frames_and_a_frame_recording_per_segment(tmp_path):
    per_segment = [(streams.IMU.at(m.segment).name, m) for _, m in imu_out(False, 0.1)]
    _record(tmp_path / "old.mcap", per_segment)
    replayed = _replay(tmp_path / "old.mcap", imu_frames=True)
    assert {name for name, _ in replayed} == {streams.IMU_FRAME.name}
    assert len(replayed) == len(per_segment) // 4 == 10
    quats = [r.quat_wxyz for _, f in replayed for r in f.readings]
    assert quats == [m.quat_wxyz for _, m in per_segment]
    # restamped onto this clock, one stamp per instant, 10 ms apart
    stamps = [f.header.stamp_ns for _, f in replayed]
    assert [b - a for a, b in itertools.pairwise(stamps)] == [10 * MS] * 9
    as_recorded = _replay(tmp_path / "old.mcap", imu_frames=False)
    assert [name for name, _ in as_recorded] == [name for name, _ in per_segment]

    framed = [(streams.IMU_FRAME.name, f) for _, f in imu_out(True, 0.1)]
    _record(tmp_path / "new.mcap", framed)
    split_back = _replay(tmp_path / "new.mcap", imu_frames=False)
    assert [name for name, _ in split_back] == [name for name, _ in per_segment]
    assert [m.quat_wxyz for _, m in split_back] == [m.quat_wxyz for _, m in per_segment]
