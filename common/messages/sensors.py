"""Sensor streams published by acquisition: sEMG blocks and IMU orientations."""

from __future__ import annotations

import math

import msgspec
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
        check_imu_reading(self)


class ImuReading(msgspec.Struct, kw_only=True, omit_defaults=True):
    """One segment's part of an ImuFrame: an ImuSample without a header of its own."""

    segment: str
    quat_wxyz: list[float]
    gyro_rad_s: list[float] | None = None
    acc_m_s2: list[float] | None = None


class ImuFrame(Message):
    """Every segment's IMU sampled at one instant (`header.stamp_ns`), in one message.

    An IMU hub that samples all segments together (the synthetic one does, with each sEMG block's
    last sample) sends one message per instant instead of one per segment: every message costs
    its publisher and each receiver tens of µs whatever its size, and four in a row hold the last
    segment back behind the other three. `samples()` gives the per-segment messages, stamped with
    the frame's header, for readers written for `sensors/imu/<segment>`."""

    readings: list[ImuReading]

    def check(self) -> None:
        if not self.readings:
            raise BadMessage("an ImuFrame needs at least one reading")
        seen = set()
        for r in self.readings:
            check_imu_reading(r)
            if r.segment in seen:
                raise BadMessage(f"segment {r.segment!r} appears twice in one frame")
            seen.add(r.segment)

    def samples(self) -> list[ImuSample]:
        """One ImuSample per segment, sharing the frame's header (to read, not to publish: the bus
        numbers and traces a message in its header)."""
        return [
            ImuSample(
                header=self.header,
                segment=r.segment,
                quat_wxyz=r.quat_wxyz,
                gyro_rad_s=r.gyro_rad_s,
                acc_m_s2=r.acc_m_s2,
            )
            for r in self.readings
        ]


def check_imu_reading(r: ImuSample | ImuReading) -> None:
    """What the bus rejects in one segment's IMU data, either form (BadMessage)."""
    if r.segment not in SEGMENTS:
        raise BadMessage(f"unknown segment {r.segment!r}, expected one of {SEGMENTS}")
    require_len("quat_wxyz", r.quat_wxyz, 4)
    require_finite("quat_wxyz", r.quat_wxyz)
    norm = math.sqrt(sum(q * q for q in r.quat_wxyz))
    if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        raise BadMessage(f"quat_wxyz is not a unit quaternion (norm {norm:.4f})")
    for name in ("gyro_rad_s", "acc_m_s2"):
        v = getattr(r, name)
        if v is not None:
            require_len(name, v, 3)
            require_finite(name, v)
