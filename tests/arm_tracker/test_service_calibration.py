"""The arm tracker service calibrates with each configured method from the synthetic operator's
cues (acquisition's source → the fake bus), and refuses a bad calibration with its reason."""

from __future__ import annotations

import numpy as np
import pytest

from common import streams
from common.messages import CalibrationCue, Header, ImuFrame, ImuSample
from common.testing import FakeBus
from services.acquisition.config import AcquisitionConfig
from services.acquisition.sources import SyntheticSource
from services.arm_tracker.config import ArmTrackerConfig
from services.arm_tracker.service import ArmTrackerService

SCENARIO = "reach_grasp_lift_functional"
THROUGH_S = 25.0  # the postures (0–11 s), the movements (11–21 s), and the reach


def run_operator(
    method: str, tmp_path, seconds: float = THROUGH_S, mute_window: str = ""
) -> ArmTrackerService:
    """Feed the operator's IMU samples and cues to an arm tracker configured with `method`."""
    acq = AcquisitionConfig()
    acq.synthetic.scenario = SCENARIO
    acq.max_backlog_ms = 0.0
    source = SyntheticSource(acq)
    bus = FakeBus(service="arm_tracker")
    cfg = ArmTrackerConfig(calibration_method=method, calibration_file=str(tmp_path / f"{method}.json"))
    svc = ArmTrackerService(cfg, bus)
    svc.start()
    t0 = bus.clock()
    source.start(t0)
    svc.truth: list[tuple[int, list[float]]] = []
    for k in range(1, round(seconds * 100) + 1):
        now = t0 + round(k * 1e7)
        bus.clock.ns = now
        for stream, msg in source.due(now):
            if stream == streams.CUE and msg.window == mute_window and mute_window:
                continue
            if stream == streams.TRUTH_ARM:
                svc.truth.append((msg.header.stamp_ns, msg.joint_rad))
            elif isinstance(msg, ImuFrame | ImuSample) or stream == streams.CUE:
                bus.inject(stream, msg)
        svc.step(now)
    return svc


def tracking_error_deg(svc: ArmTrackerService, after_s: float) -> np.ndarray:
    """Per joint, the largest |target − truth| after `after_s` (matched by stamp)."""
    truth = dict(svc.truth)
    t_start = svc.truth[0][0] + after_s * 1e9
    err = [
        np.abs(np.array(jt.joint_rad) - np.array(truth[jt.header.stamp_ns]))
        for jt in svc.bus.published(streams.JOINT_TARGET)
        if jt.header.stamp_ns in truth and jt.header.stamp_ns >= t_start
    ]
    assert err, "no joint targets after calibration"
    return np.rad2deg(np.max(err, axis=0))


@pytest.mark.parametrize("method", ["posture", "functional", "combined"])
def test_each_method_calibrates_from_the_cues_and_tracks_the_elbow(method, tmp_path):
    svc = run_operator(method, tmp_path)
    assert svc.calibration is not None and svc.calibration.method == method
    report = svc.bus.ask("arm_tracker", "calibration")[0]
    assert report["method"] == method and report["elbow"]["quality"]["hinge_twist_angle_deg"] > 80
    if method != "posture":
        assert report["elbow"]["quality"]["twist_energy_share"] > 0.9
    # the reach after calibration (21–25 s): the elbow within a few degrees of the truth (the
    # operator's noise and tremor are in it), and the forearm roll not disturbed by the elbow's method
    err = tracking_error_deg(svc, after_s=21.5)
    assert err[3] < 2.5, err
    assert err[4] < 2.5, err
    svc.stop()


def test_the_default_method_solves_at_the_third_posture_as_before(tmp_path):
    svc = run_operator("axxb", tmp_path, seconds=11.5)
    assert svc.calibration is not None and svc.calibration.method == "axxb"
    assert svc.calibration.elbow is None
    svc.stop()


def test_functional_without_its_twist_movement_waits_and_says_so(tmp_path):
    svc = run_operator("functional", tmp_path, seconds=22.0, mute_window="twist")
    assert svc.calibration is None
    assert any("twist" in n for n in svc.notes())
    svc.stop()


def test_a_twist_window_that_does_not_move_is_refused_logged_and_counted(tmp_path):
    svc = run_operator("combined", tmp_path, seconds=11.0)  # up to the end of posture 2, held still
    assert svc.calibration is None
    # the operator held posture 2 for the last second: cue that as the twist movement
    svc._on_cue(
        CalibrationCue(header=Header(stamp_ns=svc.bus.clock()), posture=-1, window="twist", window_s=1.0)
    )
    assert svc.calibration is None
    assert svc.bus.counters.get("calibration_rejected") == 1
    assert "pronation–supination window" in svc.refused  # noise moves it, about no one axis
    assert any(n.startswith("calibration refused: combined") for n in svc.notes())
    svc.stop()
