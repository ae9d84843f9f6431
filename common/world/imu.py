"""Synthetic IMUs: each segment seen through a sensor mounted at an unknown rotation (pure).

Sensor orientation (world) = Rz(heading drift) · R_link · Xᵀ · noise, where X is the fixed,
random-per-run sensor-to-link rotation the arm tracker's calibration must recover; heading drift
grows slowly (no magnetometer); gyro has a constant bias; the accelerometer sees gravity only.
"""

from __future__ import annotations

import msgspec
import numpy as np

from common.arm_model import SEGMENTS
from common.rotations import exp_so3, log_so3, random_rotation, rz

GRAVITY = np.array([0.0, 0.0, 9.81])


class ImuModelConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    rate_hz: float = 100.0
    orientation_noise_deg: float = 0.3
    heading_drift_deg_per_min: float = 0.5  # per sensor, random sign
    heading_walk_deg: float = 0.005  # random-walk step per sample (σ ≈ 0.4° after 60 s)
    gyro_bias_rad_s: float = 0.01
    gyro_noise_rad_s: float = 0.005
    acc_noise_m_s2: float = 0.05
    random_mount: bool = True  # False: sensors aligned with their links (X = I)


class ImuArray:
    def __init__(self, cfg: ImuModelConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.mounts = {s: (random_rotation(rng) if cfg.random_mount else np.eye(3)) for s in SEGMENTS}
        rate = np.deg2rad(cfg.heading_drift_deg_per_min) / 60.0
        self._drift_rate = {s: rate * rng.choice([-1.0, 1.0]) for s in SEGMENTS}
        self._walk = dict.fromkeys(SEGMENTS, 0.0)
        self._bias = {s: rng.normal(0, cfg.gyro_bias_rad_s, 3) for s in SEGMENTS}
        self._prev: dict[str, np.ndarray] = {}

    def measure(
        self, t_s: float, links: dict[str, np.ndarray]
    ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(orientation matrix, gyro rad/s in sensor frame, acc m/s² in sensor frame) per segment."""
        cfg = self.cfg
        dt = 1.0 / cfg.rate_hz
        out = {}
        for s in SEGMENTS:
            true_sensor = links[s] @ self.mounts[s].T
            self._walk[s] += np.deg2rad(cfg.heading_walk_deg) * self.rng.standard_normal()
            heading = self._drift_rate[s] * t_s + self._walk[s]
            noise = exp_so3(np.deg2rad(cfg.orientation_noise_deg) * self.rng.standard_normal(3))
            measured = rz(heading) @ true_sensor @ noise
            prev = self._prev.get(s, true_sensor)
            gyro = (
                log_so3(prev.T @ true_sensor) / dt
                + self._bias[s]
                + cfg.gyro_noise_rad_s * self.rng.standard_normal(3)
            )
            self._prev[s] = true_sensor
            acc = true_sensor.T @ GRAVITY + cfg.acc_noise_m_s2 * self.rng.standard_normal(3)
            out[s] = (measured, gyro, acc)
        return out
