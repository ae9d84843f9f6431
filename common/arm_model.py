"""The 7-DOF arm convention shared by the synthetic operator and the arm tracker.

Joints (radians): shoulder yaw-pitch-roll (q1..q3, ZYX), elbow flexion (q4, about the upper arm's
y axis), wrist yaw-pitch-roll (q5..q7, ZYX). These are the K-Arm's joint variables (docs/robot.md, the DH
table, offsets excluded), so joint targets go to the robot unchanged.

Segment chain: R_upper = R_torso · Rs(q1..q3), R_fore = R_upper · Ry(q4), R_hand = R_fore · Rw(q5..q7).
"""

from __future__ import annotations

import numpy as np

from common.rotations import axis_rotations, ry, zyx, zyx_many

SEGMENTS = ("torso", "upper_arm", "forearm", "hand")
N_JOINTS = 7
# K-Arm joint limits (rad); the arm tracker clamps to these and flags what it clamped
JOINT_LIMITS_RAD = np.array(
    [
        [-2.6, 2.6],
        [-1.6, 1.6],
        [-2.6, 2.6],
        [0.0, 2.5],
        [-2.6, 2.6],
        [-1.4, 1.4],
        [-1.0, 1.0],
    ]
)
# K-Arm joint velocity limits (rad/s): the robot never commands faster; fault checks and the
# run summary judge recorded joint speeds against them
VELOCITY_LIMIT_RAD_S = (2.0, 2.0, 2.5, 2.5, 3.0, 3.0, 3.0)
# Calibration postures: known joint angles the operator holds for a few seconds.
# Chosen so that each joint group rotates about two different axes between postures, which is
# what AX = XB needs to be solvable (two rotation pairs with non-parallel axes).
CALIBRATION_POSTURES_RAD = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, -1.2, 0.0, 1.3, 0.0, 0.6, 0.0],
        [1.0, -0.6, 0.8, 0.5, 0.9, -0.4, 0.5],
    ]
)


def shoulder(q: np.ndarray) -> np.ndarray:
    return zyx(q[0], q[1], q[2])


def elbow(q: np.ndarray) -> np.ndarray:
    return ry(q[3])


def wrist(q: np.ndarray) -> np.ndarray:
    return zyx(q[4], q[5], q[6])


def joint_rotations(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative rotations torso→upper arm, upper arm→forearm, forearm→hand."""
    return shoulder(q), elbow(q), wrist(q)


def segment_orientations(R_torso: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
    """World orientations of the four segments for joint angles q."""
    R_upper = R_torso @ shoulder(q)
    R_fore = R_upper @ elbow(q)
    return {"torso": R_torso, "upper_arm": R_upper, "forearm": R_fore, "hand": R_fore @ wrist(q)}


def segment_orientations_many(R_torso: np.ndarray, q: np.ndarray) -> np.ndarray:
    """`segment_orientations` of n frames at once: (n, 4, 3, 3) in SEGMENTS order, the same
    products in the same order (so the same bits) as one frame at a time."""
    R_upper = R_torso @ zyx_many(q[:, 0], q[:, 1], q[:, 2])
    R_fore = R_upper @ axis_rotations("y", q[:, 3])
    return np.stack([R_torso, R_upper, R_fore, R_fore @ zyx_many(q[:, 4], q[:, 5], q[:, 6])], axis=1)
