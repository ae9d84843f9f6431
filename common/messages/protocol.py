"""Experiment-protocol events: what the operator was cued to do (not sensor data, not truth)."""

from __future__ import annotations

from common.messages.base import Message


class CalibrationCue(Message):
    """The operator is now holding calibration posture `posture` (CALIBRATION_POSTURES_RAD[k]).

    In a lab the experimenter presses a key; the synthetic operator sends it itself.
    """

    posture: int
    phase: str = ""
