"""Experiment-protocol events: what the operator was cued to do (not sensor data, not truth)."""

from __future__ import annotations

from common.messages.base import Message


class CalibrationCue(Message):
    """The operator is now holding calibration posture `posture` (CALIBRATION_POSTURES_RAD[k]),
    or, with `window` set (`flexion`, `twist`; posture −1), has just performed that calibration
    movement over the last `window_s` seconds.

    In a lab the experimenter presses a key; the synthetic operator sends it itself.
    """

    posture: int
    phase: str = ""
    window: str = ""
    window_s: float = 0.0
