"""The tracker's per-sample work, shared by the live service and the offline evaluation (pure)."""

from __future__ import annotations

import numpy as np

from services.arm_tracker.calibration import Calibration
from services.arm_tracker.filters import make_filter
from services.arm_tracker.joints import clamp_to_limits, joint_angles, unwrap_like


class JointPipeline:
    """orientations → joint angles → continuity → limits → filter. One instance per stream."""

    def __init__(self, calibration: Calibration, filter_name: str, rate_hz: float) -> None:
        self.calibration = calibration
        self.filter = make_filter(filter_name, rate_hz)
        self._previous: np.ndarray | None = None

    def __call__(self, S: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        q = unwrap_like(joint_angles(S, self.calibration), self._previous)
        self._previous = q
        q, clamped = clamp_to_limits(q)
        return self.filter(q), clamped

    def reset(self) -> None:
        """After a gap in the input: restart the filter on the next sample, without a jump."""
        self.filter.reset()
        self._previous = None
