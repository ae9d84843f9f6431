"""The arm tracker gives the same joint targets, to the bit, whether the IMUs come as one
`sensors/imus` frame per instant or as four `sensors/imu/<segment>` streams."""

from __future__ import annotations

import numpy as np
import pytest

from common import streams
from common.messages import ImuFrame, ImuSample
from common.testing import FakeBus
from services.acquisition.config import AcquisitionConfig
from services.acquisition.sources import SyntheticSource
from services.arm_tracker.config import ArmTrackerConfig
from services.arm_tracker.service import ArmTrackerService

SECONDS = 16.0  # the three calibration postures (0–11 s), then the reach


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
