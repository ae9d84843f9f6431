"""The arm tracker gives the same joint targets, to the bit, whether the IMUs come as one
`sensors/imus` frame per instant or as four `sensors/imu/<segment>` streams."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from common import keys, streams
from common.mcap_io import McapWriter
from common.messages import ImuFrame, ImuSample
from common.testing import FakeBus
from services.acquisition.config import AcquisitionConfig
from services.acquisition.sources import McapSource, SyntheticSource
from services.arm_tracker.config import ArmTrackerConfig
from services.arm_tracker.service import ArmTrackerService

SECONDS = 16.0  # the three calibration postures (0–11 s), then the reach
T0 = 1_000_000_000


def track(imu_frames: bool, tmp_path, drop_segment_at_s: float = 0.0) -> tuple[ArmTrackerService, int]:
    """The synthetic session through acquisition's source into an arm tracker on a fake bus;
    the IMU messages it received. `drop_segment_at_s`: the forearm falls silent from then on."""
    acq = AcquisitionConfig(imu_frames=imu_frames, max_backlog_ms=0.0)
    source = SyntheticSource(acq)
    bus = FakeBus(service="arm_tracker")
    svc = ArmTrackerService(ArmTrackerConfig(calibration_file=str(tmp_path / f"cal_{imu_frames}.json")), bus)
    svc.start()
    t0 = bus.clock()
    source.start(t0)
    received = 0
    for k in range(1, round(SECONDS * 200) + 1):  # acquisition's 200 Hz wake-ups
        now = t0 + k * 5_000_000
        bus.clock.ns = now
        for stream, msg in source.due(now):
            if drop_segment_at_s and now - t0 > drop_segment_at_s * 1e9:
                if isinstance(msg, ImuSample) and msg.segment == "forearm":
                    continue
                if isinstance(msg, ImuFrame):
                    msg.readings = [r for r in msg.readings if r.segment != "forearm"]
            if isinstance(msg, ImuFrame | ImuSample) or stream == streams.CUE:
                bus.inject(stream, msg)
                received += isinstance(msg, ImuFrame | ImuSample)
        if k % 4 == 0:  # the tracker's 50 Hz watchdog
            svc.step(now)
    return svc, received


def test_frames_and_per_segment_streams_give_bit_identical_joint_targets(tmp_path):
    framed, n_frames = track(True, tmp_path)
    split, n_samples = track(False, tmp_path)
    a = framed.bus.published(streams.JOINT_TARGET)
    b = split.bus.published(streams.JOINT_TARGET)
    assert framed.calibration is not None and split.calibration is not None
    assert len(a) == len(b) > 400, "targets at the IMU rate after the calibration"
    assert n_samples == 4 * n_frames, "four messages per instant against one"
    qa = np.array([t.joint_rad for t in a])
    qb = np.array([t.joint_rad for t in b])
    assert np.max(np.abs(qa - qb)) == 0.0
    assert [t.clamped for t in a] == [t.clamped for t in b]
    assert [t.header.stamp_ns for t in a] == [t.header.stamp_ns for t in b]
    assert framed.status() == split.status() == "ok"


@pytest.mark.parametrize("imu_frames", [True, False])
def test_a_segment_missing_from_the_frames_goes_stale_as_a_silent_stream_does(imu_frames, tmp_path):
    svc, _ = track(imu_frames, tmp_path, drop_segment_at_s=14.0)
    assert svc.status() == "degraded" and "forearm" in svc.notes()[-1]
    last = svc.bus.published(streams.JOINT_TARGET)[-1].header.stamp_ns
    assert last < svc.bus.clock() - 1.5e9, "no targets on a missing segment"
    assert svc.gauges()["max_input_age_ms"] > 1000


def test_a_recording_made_before_frames_replays_into_the_same_targets_either_way(tmp_path):
    """A per-segment recording through acquisition's mcap source, joined into frames (the default)
    or as recorded: the tracker, calibrated as it was live, gives the same targets to the bit."""
    live, _ = track(False, tmp_path)  # calibrates from the cues and saves the calibration
    source = SyntheticSource(AcquisitionConfig(imu_frames=False, max_backlog_ms=0.0))
    source.start(T0)
    w = McapWriter(tmp_path / "old.mcap", info={"rig": "test"})
    for k in range(1, round(SECONDS * 200) + 1):
        for stream, msg in source.due(T0 + k * 5_000_000):
            if isinstance(msg, ImuSample):
                w.write(keys.key("test", stream.name), "ImuSample", msgspec.json.encode(msg),
                        msg.header.stamp_ns + 100_000, msg.header.stamp_ns, k)  # fmt: skip
    w.close()
    targets = {}
    for imu_frames in (True, False):
        bus = FakeBus(service="arm_tracker")
        cfg = ArmTrackerConfig(calibration_file=live.config.calibration_file)
        svc = ArmTrackerService(cfg, bus)
        svc.start()
        replay = McapSource(AcquisitionConfig(source="mcap", mcap=str(tmp_path / "old.mcap"), loop=False,
                                              imu_frames=imu_frames))  # fmt: skip
        replay.start(bus.clock())
        while not replay.finished:
            bus.clock.ns += 5_000_000
            for stream, msg in replay.due(bus.clock.ns):
                assert (stream == streams.IMU_FRAME) == imu_frames
                bus.inject(stream, msg)
            svc.step(bus.clock.ns)
        targets[imu_frames] = np.array([t.joint_rad for t in bus.published(streams.JOINT_TARGET)])
    assert len(targets[True]) == len(targets[False]) > 1000
    assert np.max(np.abs(targets[True] - targets[False])) == 0.0
