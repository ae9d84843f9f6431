"""Sensor streams published by acquisition: sEMG blocks and IMU orientations."""

from __future__ import annotations

import math

import numpy as np

from common.messages.base import BadMessage, Message, require_finite, require_len
from common.messages.header import NDArray

SEGMENTS = ("torso", "upper_arm", "forearm", "hand")
MAX_EMG_CHANNELS = 512  # high-density grids (OT Bioelettronica: 64–256 per adapter, several adapters)
QUAT_NORM_TOLERANCE = 1e-2


class EmgBlock(Message):
    """A block of consecutive sEMG samples, all channels; `header.stamp_ns` is its newest sample."""

    rate_hz: float
    samples: NDArray  # (n_samples, n_channels)
    first_index: int = 0  # index of the first sample since the stream started: gaps show loss
    units: str = "mV"
    flags: list[str] = []  # e.g. "nan_samples_zeroed": the source repaired data
    source: str = ""  # where the samples came from ("synthetic", a recording's name, an LSL stream)

    def array(self) -> np.ndarray:
        return self.samples.to_numpy()

    def check(self) -> None:
        if not (self.rate_hz > 0 and math.isfinite(self.rate_hz)):
            raise BadMessage(f"rate_hz must be positive, got {self.rate_hz}")
        try:
            a = self.samples.to_numpy()
        except (ValueError, TypeError) as e:
            raise BadMessage(f"samples: {e}") from e
        if a.ndim != 2 or a.shape[0] == 0 or not (1 <= a.shape[1] <= MAX_EMG_CHANNELS):
            raise BadMessage(f"samples must be (n>0, 1..{MAX_EMG_CHANNELS}), got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise BadMessage(f"samples must be numeric, got dtype {a.dtype}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise BadMessage("samples hold NaN or Inf")


class ImuSample(Message):
    """Orientation of one body segment's IMU (sensor frame in the world), w-x-y-z unit quaternion."""

    segment: str
    quat_wxyz: list[float]
    gyro_rad_s: list[float] | None = None
    acc_m_s2: list[float] | None = None

    def check(self) -> None:
        if self.segment not in SEGMENTS:
            raise BadMessage(f"unknown segment {self.segment!r}, expected one of {SEGMENTS}")
        require_len("quat_wxyz", self.quat_wxyz, 4)
        require_finite("quat_wxyz", self.quat_wxyz)
        norm = math.sqrt(sum(q * q for q in self.quat_wxyz))
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise BadMessage(f"quat_wxyz is not a unit quaternion (norm {norm:.4f})")
        for name in ("gyro_rad_s", "acc_m_s2"):
            v = getattr(self, name)
            if v is not None:
                require_len(name, v, 3)
                require_finite(name, v)
