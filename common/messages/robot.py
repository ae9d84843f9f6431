"""State of the simulated robot arm and hand, with the traces of the commands it applied."""

from __future__ import annotations

from common.messages.base import Message
from common.messages.header import Header


class RobotState(Message):
    """Published at 100 Hz. `header` continues the hand intent's trace (sEMG → actuation);
    `arm_command` is the applied joint target's header (IMU → actuation); `*_applied_ns` are
    when each command was first applied in the 1 kHz loop."""

    joint_rad: list[float]
    joint_vel_rad_s: list[float]
    torque_nm: list[float]
    finger_rad: list[float]
    fingertip_force_n: dict[str, float]
    grasp_force_n: float  # sum of fingertip normal forces on objects
    desired_force_n: float  # what the hand controller is applying now (after watchdog and limits)
    gesture: str
    object_pos_m: dict[str, list[float]]
    arm_mode: str  # "tracking" | "hold" (stale targets: hold position and damp)
    hand_mode: str  # "tracking" | "hold" (stale intent while holding: keep at least f_min)
    flags: list[str] = []  # "torque_clamped", "force_clamped", ...
    object_quat_wxyz: dict[str, list[float]] = {}
    arm_command: Header | None = None
    arm_applied_ns: int = 0
    hand_applied_ns: int = 0
