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
