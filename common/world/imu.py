"""Synthetic IMUs: each segment seen through a sensor mounted at an unknown rotation (pure).

Sensor orientation (world) = Rz(heading drift) · R_link · Xᵀ · noise, where X is the fixed,
random-per-run sensor-to-link rotation the arm tracker's calibration must recover; heading drift
grows slowly (no magnetometer); gyro has a constant bias; the accelerometer sees gravity only.
"""

from __future__ import annotations

import msgspec
import numpy as np

from common.arm_model import SEGMENTS
from common.rotations import exp_so3_many, log_so3_many, random_rotation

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
        drift_rate = {s: rate * rng.choice([-1.0, 1.0]) for s in SEGMENTS}
        bias = {s: rng.normal(0, cfg.gyro_bias_rad_s, 3) for s in SEGMENTS}
        # the segments side by side, in SEGMENTS order, for one numpy pass per frame
        self._mounts_t = np.stack([self.mounts[s].T for s in SEGMENTS])
        self._drift_rate = np.array([drift_rate[s] for s in SEGMENTS])
        self._bias = np.stack([bias[s] for s in SEGMENTS])
        self._walk = np.zeros(len(SEGMENTS))
        self._prev: np.ndarray | None = None

    def measure(
        self, t_s: float, links: dict[str, np.ndarray]
    ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(orientation matrix, gyro rad/s in sensor frame, acc m/s² in sensor frame) per segment."""
        measured, gyro, acc = self.measure_many(np.array([t_s]), np.stack([links[s] for s in SEGMENTS])[None])
        return {seg: (measured[0, i], gyro[0, i], acc[0, i]) for i, seg in enumerate(SEGMENTS)}

    def measure_many(self, t_s: np.ndarray, links: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n consecutive frames at once (t_s (n,), links (n, segments, 3, 3) in SEGMENTS order):
        orientations (n, segments, 3, 3), gyro and acc (n, segments, 3).

        The same numbers as n calls of one frame: the draws come in the same order, the heading
        walk accumulates frame after frame, and each frame's gyro differences against the last."""
        cfg = self.cfg
        n, n_seg = len(t_s), len(SEGMENTS)
        # per frame and segment, in this order: heading walk (1), orientation noise (3), gyro (3), acc (3)
        draws = self.rng.standard_normal((n, n_seg, 10))
        true_sensor = links @ self._mounts_t
        steps = np.deg2rad(cfg.heading_walk_deg) * draws[:, :, 0]
        walk = np.cumsum(np.concatenate([self._walk[None], steps]), axis=0)[1:]  # sequential sums
        heading = self._drift_rate * t_s[:, None] + walk
        c, s = np.cos(heading), np.sin(heading)
        heading_rot = np.zeros((n, n_seg, 3, 3))
        heading_rot[..., 0, 0], heading_rot[..., 0, 1] = c, -s
        heading_rot[..., 1, 0], heading_rot[..., 1, 1] = s, c
        heading_rot[..., 2, 2] = 1.0
        noise = exp_so3_many(np.deg2rad(cfg.orientation_noise_deg) * draws[:, :, 1:4].reshape(-1, 3))
        measured = heading_rot @ true_sensor @ noise.reshape(n, n_seg, 3, 3)
        first = true_sensor[0] if self._prev is None else self._prev
        prev = np.concatenate([first[None], true_sensor[:-1]])
        turn = np.transpose(prev, (0, 1, 3, 2)) @ true_sensor
        gyro = (
            log_so3_many(turn.reshape(-1, 3, 3)).reshape(n, n_seg, 3) * cfg.rate_hz
            + self._bias
            + cfg.gyro_noise_rad_s * draws[:, :, 4:7]
        )
        self._walk = walk[-1].copy()
        self._prev = true_sensor[-1]
        acc = np.transpose(true_sensor, (0, 1, 3, 2)) @ GRAVITY + cfg.acc_noise_m_s2 * draws[:, :, 7:10]
        return measured, gyro, acc
