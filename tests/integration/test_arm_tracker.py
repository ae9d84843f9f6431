"""The arm tracker as a real process: calibration from the cued postures, tracking, stale input."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from common import streams
from common.arm_model import SEGMENTS, segment_orientations
from common.clock import now_ns
from common.messages import Header, ImuFrame, ImuReading, ImuSample, JointTarget
from common.rotations import matrix_to_quat
from services.arm_tracker.calibration import Calibration
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("imu_frames", [True, False])
def test_calibrates_from_the_synthetic_cues_and_tracks_the_true_angles(hub, tmp_path, imu_frames):
    truth: list = []
    targets: list[JointTarget] = []

    hub.bus.subscribe(streams.TRUTH_ARM, truth.append)
    hub.bus.subscribe(streams.JOINT_TARGET, targets.append)
    alive = alive_set(hub)
    cal_file = tmp_path / "cal.json"
    hub.spawn("arm_tracker", f'arm_tracker.calibration_file="{cal_file}"', log=tmp_path / "arm.log")
    wait_until(lambda: "arm_tracker" in alive, 20, "arm tracker alive")
    hub.spawn("acquisition", "acquisition.synthetic.seed=11", "acquisition.wait_for_subscriber_s=0",
              f"acquisition.imu_frames={str(imu_frames).lower()}")  # fmt: skip
    wait_until(lambda: len(targets) > 600, 60, "joint targets after calibration")
    assert json.loads(cal_file.read_text())["version"] == 2
    by_stamp = {s.header.stamp_ns: np.array(s.joint_rad) for m in truth for s in m.samples()}
    err = np.array(
        [
            np.array(m.joint_rad) - by_stamp[m.header.stamp_ns]
            for m in targets[100:]
            if m.header.stamp_ns in by_stamp
        ]
    )
    rmse = np.rad2deg(np.sqrt((err**2).mean(axis=0)))
    print(f"\nlive joint RMSE per joint (deg): {np.round(rmse, 2)}")
    assert len(err) > 400 and rmse.max() < 3.0
    # provenance (the IMU → joint latency's origin): the frame's, or the four samples'
    expected = {streams.IMU_FRAME.name} if imu_frames else {streams.IMU.at(s).name for s in SEGMENTS}
    assert {o.stream for o in targets[-1].header.origin} == expected


def test_stale_imu_stops_joint_targets_marks_degraded_and_recovers(hub, tmp_path):
    cal_file = tmp_path / "identity.json"
    cal_file.write_text(json.dumps(Calibration.identity().to_json()))
    targets: list[JointTarget] = []
    hub.bus.subscribe(streams.JOINT_TARGET, targets.append)
    alive = alive_set(hub)
    proc = hub.spawn("arm_tracker", f'arm_tracker.calibration_file="{cal_file}"', log=tmp_path / "arm.log")
    wait_until(lambda: "arm_tracker" in alive, 20, "arm tracker alive")
    pubs = {s: hub.bus.publisher(streams.IMU.at(s)) for s in SEGMENTS}
    q = np.array([0.2, -0.5, 0.1, 1.0, 0.1, 0.2, 0.0])
    links = segment_orientations(np.eye(3), q)

    def tick(segments=SEGMENTS, quat=None):
        stamp = now_ns()
        for s in segments:
            pubs[s].put(
                ImuSample(
                    header=Header(stamp_ns=stamp),
                    segment=s,
                    quat_wxyz=quat or matrix_to_quat(links[s]).tolist(),
                )
            )
        time.sleep(0.01)

    def status():
        answers = hub.bus.ask("arm_tracker", "status", timeout_s=2)
        return answers[0] if answers else {}

    for _ in range(150):
        tick()
    wait_until(lambda: len(targets) > 50, 10, "targets while all IMUs are fresh")
    assert np.allclose(targets[-1].joint_rad, q, atol=1e-3)
    for _ in range(50):  # the forearm IMU goes silent
        tick([s for s in SEGMENTS if s != "forearm"])
    n_stale = len(targets)
    for _ in range(50):
        tick([s for s in SEGMENTS if s != "forearm"])
    assert len(targets) == n_stale, "nothing published from stale input"
    wait_until(lambda: status().get("status") == "degraded", 5, "degraded health")
    assert any("forearm" in n for n in status()["notes"])
    # bad quaternions are rejected and counted, never used
    before = status()["counters"].get("rejected.invalid", 0)
    for bad in ([float("nan"), 0, 0, 1], [2.0, 0, 0, 0]):
        pubs["hand"].put(ImuSample(header=Header(stamp_ns=now_ns()), segment="hand", quat_wxyz=bad))
    good = [ImuReading(segment=s, quat_wxyz=matrix_to_quat(links[s]).tolist()) for s in SEGMENTS]
    hub.bus.publisher(streams.IMU_FRAME).put(  # one bad part refuses the whole frame
        ImuFrame(
            header=Header(stamp_ns=now_ns()),
            readings=[*good[:3], ImuReading(segment="hand", quat_wxyz=[1e300, 0, 0, 0])],
        )
    )
    wait_until(
        lambda: status()["counters"].get("rejected.invalid", 0) == before + 3, 5, "bad quaternions counted"
    )
    for _ in range(100):  # the forearm comes back
        tick()
    wait_until(lambda: len(targets) > n_stale + 30, 10, "targets again")
    wait_until(lambda: status().get("status") == "ok", 5, "ok health")
    assert np.allclose(targets[-1].joint_rad, q, atol=1e-3)
    assert stop(proc) == 0
