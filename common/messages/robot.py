"""State of the simulated robot arm and hand, with the traces of the commands it applied."""

from __future__ import annotations

import msgspec

from common.messages.base import Message, require_finite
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


class BodyPose(msgspec.Struct, array_like=True):
    """[name, x, y, z, qw, qx, qy, qz]: one simulated body in the world frame (m)."""

    name: str
    x: float
    y: float
    z: float
    qw: float
    qx: float
    qy: float
    qz: float


class Shape(msgspec.Struct, array_like=True):
    """[body, kind, size, pose in the body's frame, rgba]: one geom, for viewers to draw."""

    body: str  # "world" for the table and pedestals
    kind: str  # "box" | "cylinder" | "sphere"
    size_m: list[float]  # full extents x, y, z (a cylinder: diameter, diameter, height)
    pose: list[float]  # x, y, z, qw, qx, qy, qz
    rgba: list[float]


class RobotScene(Message):
    """The simulation's bodies in the world frame, for viewers (common/viewer.py makes Foxglove's
    3D scene of it), 20 Hz. `shapes` (body-fixed geometry) comes with every 20th message;
    `fingertip_force_n` with each, for force arrows at the fingertip bodies."""

    bodies: list[BodyPose] = []
    shapes: list[Shape] = []
    fingertip_force_n: dict[str, float] = {}
    fingertip_pos_m: dict[str, list[float]] = {}  # world
    joint_rad: list[float] = []  # the joints behind these poses, to check them against MuJoCo
    finger_rad: list[float] = []

    def check(self) -> None:
        for b in self.bodies:
            require_finite(f"body {b.name}", (b.x, b.y, b.z, b.qw, b.qx, b.qy, b.qz))
