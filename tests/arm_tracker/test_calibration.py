"""Calibration and joint angles against synthetic truth (noise-free: closed-form accuracy)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.arm_model import CALIBRATION_POSTURES_RAD, SEGMENTS, segment_orientations
from common.rotations import angle_between, random_rotation
from services.arm_tracker.calibration import Calibration, CalibrationError, calibrate
from services.arm_tracker.joints import joint_angles

seeds = st.integers(0, 2**32 - 1)


def sensors(torso: np.ndarray, q: np.ndarray, mounts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Sensor orientation = link · Xᵀ (X = sensor-to-link)."""
    links = segment_orientations(torso, q)
    return {s: links[s] @ mounts[s].T for s in SEGMENTS}


def random_rig(seed: int):
    rng = np.random.default_rng(seed)
    return rng, {s: random_rotation(rng) for s in SEGMENTS}, random_rotation(rng)


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_calibration_recovers_every_sensor_to_link_rotation_within_0_1_deg(seed):
    _, mounts, torso = random_rig(seed)
    cal = calibrate([sensors(torso, q, mounts) for q in CALIBRATION_POSTURES_RAD])
    for s in SEGMENTS:
        assert np.rad2deg(angle_between(cal.X[s], mounts[s])) < 0.1, s
    assert np.rad2deg(angle_between(cal.forearm_wrist, mounts["forearm"])) < 0.1
    assert max(max(r) for r in cal.residual_deg.values()) < 0.1


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_joint_angles_within_0_5_deg_noise_free(seed):
    rng, mounts, torso = random_rig(seed)
    cal = calibrate([sensors(torso, q, mounts) for q in CALIBRATION_POSTURES_RAD])
    # away from gimbal lock (|pitch| < 80°), inside the robot's range
    lo = np.array([-2.5, -1.4, -2.5, 0.05, -2.5, -1.3, -0.9])
    q = rng.uniform(lo, -lo * np.array([1, 1, 1, -40, 1, 1, 1]))
    q[3] = rng.uniform(0.05, 2.4)
    got = joint_angles(sensors(torso, q, mounts), cal)
    assert np.rad2deg(np.abs(got - q)).max() < 0.5


def test_postures_too_close_are_refused_with_the_condition_number():
    _, mounts, torso = random_rig(1)
    held = CALIBRATION_POSTURES_RAD.copy()
    held[2] = held[1] + 0.01  # the subject barely moved from the second posture to the third
    with pytest.raises(CalibrationError, match=r"ill-conditioned \(condition number \d+"):
        calibrate([sensors(torso, q, mounts) for q in held])


def test_a_posture_not_held_as_cued_is_refused_by_its_residual():
    _, mounts, torso = random_rig(3)
    held = CALIBRATION_POSTURES_RAD.copy()
    held[1, 1] += 0.3  # 17° off in one posture, still well conditioned
    with pytest.raises(CalibrationError, match="residual"):
        calibrate([sensors(torso, q, mounts) for q in held])


def test_calibration_survives_a_json_round_trip():
    _, mounts, torso = random_rig(2)
    cal = calibrate([sensors(torso, q, mounts) for q in CALIBRATION_POSTURES_RAD])
    back = Calibration.from_json(cal.to_json())
    for s in SEGMENTS:
        assert angle_between(back.X[s], cal.X[s]) < 1e-9
    with pytest.raises(CalibrationError, match="malformed"):
        Calibration.from_json({"X_quat_wxyz": {"torso": "x"}})


def test_a_forearm_sensor_that_turns_with_pronation_feeds_the_forearm_roll_once_the_elbow_is_two_hinges():
    """A distal forearm sensor (the study's mount) turns with pronation p: the AX = XB wrist frame
    turns with it and q5 loses p; the two-hinge elbow calibration puts it back into q5."""
    from common.rotations import ry, rz
    from services.arm_tracker.calibration import ForearmCalibration

    _, mounts, torso = random_rig(5)
    cal = calibrate([sensors(torso, q, mounts) for q in CALIBRATION_POSTURES_RAD])
    q = np.array([0.3, -0.4, 0.2, 1.1, 0.25, 0.3, -0.2])
    p = 0.6  # pronation between the elbow and the forearm sensor
    links = segment_orientations(torso, q)
    turned = links["upper_arm"] @ ry(q[3]) @ rz(p)  # the forearm's distal part, where the sensor sits
    S = {s: links[s] @ mounts[s].T for s in SEGMENTS}
    S["forearm"] = turned @ mounts["forearm"].T
    S["hand"] = turned @ links["forearm"].T @ links["hand"] @ mounts["hand"].T
    q_robot = q.copy()
    q_robot[4] += p  # what the K-Arm's forearm roll must do for the hand to reach the human's orientation
    assert abs(joint_angles(S, cal)[4] - q_robot[4]) > np.deg2rad(20)  # AX = XB alone: pronation lost
    S0 = sensors(torso, np.zeros(7), mounts)
    cal.elbow = ForearmCalibration(
        "functional",
        S0["upper_arm"].T @ S0["forearm"],
        mounts["upper_arm"] @ [0, 1, 0],
        mounts["forearm"] @ [0, 0, 1],
    )
    assert np.rad2deg(np.abs(joint_angles(S, cal) - q_robot)).max() < 0.1
    back = Calibration.from_json(cal.to_json())
    assert back.method == "functional" and np.allclose(back.elbow.hinge_upper, cal.elbow.hinge_upper)
