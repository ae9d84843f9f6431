"""What the trackers decide: arm joint targets and hand intent."""

from __future__ import annotations

from common.messages.base import BadMessage, Message, require_finite, require_len

GESTURES = ("rest", "power", "pinch", "open")
N_ARM_JOINTS = 7


class JointTarget(Message):
    """7 arm joint angles in radians (shoulder 3, elbow 1, wrist 3), K-Arm convention."""

    joint_rad: list[float]
    clamped: list[bool] = []  # per joint: the tracker clamped it to the robot's limit
    filter: str = ""

    def check(self) -> None:
        require_len("joint_rad", self.joint_rad, N_ARM_JOINTS)
        require_finite("joint_rad", self.joint_rad)


class HandIntent(Message):
    """Gesture class with probabilities, desired grasp force and the force estimator's state."""

    gesture: str
    force_n: float
    probabilities: dict[str, float] = {}
    estimator_state: str = ""  # "transient" | "steady" | ""
    x_star: float | None = None  # last local maximum of the sEMG norm (steady-state tangent point)

    def check(self) -> None:
        if self.gesture not in GESTURES:
            raise BadMessage(f"unknown gesture {self.gesture!r}, expected one of {GESTURES}")
        require_finite("force_n", [self.force_n])
        if self.force_n < 0:
            raise BadMessage(f"force_n must be >= 0, got {self.force_n}")
        require_finite("probabilities", self.probabilities.values())
