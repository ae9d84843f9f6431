"""Per-segment IMU samples joined into one ImuFrame per sampling instant (`acquisition.imu_frames`).

A recording made before frames holds `sensors/imu/<segment>` messages: replayed with frames on,
the samples of one instant (one stamp) leave as one `sensors/imus` message, as a live hub's would.
"""

from __future__ import annotations

import msgspec

from common.messages import Header, ImuFrame, ImuReading, ImuSample


class ImuFrameJoiner:
    """Holds the samples of the current instant; a frame leaves when every segment of `segments`
    has come, or when a sample of another instant (or a segment seen twice) shows it is over."""

    def __init__(self, segments: tuple[str, ...]) -> None:
        self.segments = frozenset(segments)
        self._pending: list[ImuSample] = []

    def add(self, sample: ImuSample) -> list[ImuFrame]:
        """The frames this sample completes (none, one, or the previous instant's and its own)."""
        out = []
        pending = self._pending
        if pending and (
            sample.header.stamp_ns != pending[0].header.stamp_ns
            or any(p.segment == sample.segment for p in pending)
        ):
            out.append(self._join())
        self._pending.append(sample)
        if {p.segment for p in self._pending} >= self.segments:
            out.append(self._join())
        return out

    def flush(self) -> list[ImuFrame]:
        """What is held, as a frame (at the end of a recording)."""
        return [self._join()] if self._pending else []

    def _join(self) -> ImuFrame:
        held, self._pending = self._pending, []
        readings = [
            ImuReading(segment=s.segment, quat_wxyz=s.quat_wxyz, gyro_rad_s=s.gyro_rad_s, acc_m_s2=s.acc_m_s2)
            for s in held
        ]
        return ImuFrame(header=Header(stamp_ns=held[0].header.stamp_ns), readings=readings)


def split(frame: ImuFrame) -> list[ImuSample]:
    """A frame as per-segment samples, each with a header of its own (to publish)."""
    return [
        ImuSample(header=Header(stamp_ns=frame.header.stamp_ns), **msgspec.structs.asdict(r))
        for r in frame.readings
    ]
