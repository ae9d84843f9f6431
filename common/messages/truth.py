"""Ground truth of the synthetic operator: for scoring only, never an input to a controller."""

from __future__ import annotations

from common.messages.base import Message


class ArmTruth(Message):
    """True human joint angles (shoulder 3, elbow 1, wrist 3), radians, in the K-Arm convention."""

    joint_rad: list[float]
    phase: str = ""


class HandTruth(Message):
    """True gesture, grasp force and the onset of the current gesture."""

    gesture: str
    force_n: float
    activation: float = 0.0
    onset_ns: int = 0
    phase: str = ""
