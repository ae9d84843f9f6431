from __future__ import annotations

from typing import Literal

from common.service import ServiceConfig


class ArmTrackerConfig(ServiceConfig):
    rate_hz: float = 50.0  # watchdog loop; joint targets are computed as IMU samples arrive
    filter: Literal["lowpass", "one_euro", "none"] = "one_euro"
    imu_rate_hz: float = 100.0
    max_input_age_ms: float = 100.0  # an IMU older than this is stale: publish nothing
    sync_tolerance_ms: float = 5.0  # the four samples of one tick must be this close in time
    capture_window_s: float = 1.0  # orientations averaged when a calibration posture is captured
    calibration_file: str = "runs/arm_calibration.json"  # saved after each calibration, loaded at start
    # How the elbow–forearm pair is calibrated (docs/arm_recordings.md): `axxb` the paper's three
    # postures; `posture` hinge from postures 0→1; `functional` hinge and twist from the cued
    # flexion and twist movements; `combined` hinge from the postures, twist from the movement.
    # Shoulder and wrist use the three postures' AX = XB in every case. The movement windows are
    # cued by a scenario that has them (reach_grasp_lift_functional).
    calibration_method: Literal["axxb", "posture", "functional", "combined"] = "axxb"
    # the forearm's proximal direction (world) while posture 0 is held: the `posture` method's twist
    neutral_forearm_axis_world: tuple[float, float, float] = (0.0, 0.0, 1.0)
    window_history_s: float = 6.0  # the longest calibration movement a cue can ask for
