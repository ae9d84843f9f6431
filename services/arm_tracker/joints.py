"""Joint angles from calibrated segment orientations (pure): ZYX for shoulder and wrist, one angle
for the elbow, continuity across ±π, and the robot's limits."""

from __future__ import annotations

import math

import numpy as np

from common.arm_model import JOINT_LIMITS_RAD
from common.rotations import zyx_angles
from services.arm_tracker.calibration import Calibration


def joint_angles(S: dict[str, np.ndarray], cal: Calibration) -> np.ndarray:
    """7 angles from world sensor orientations S[segment]."""
    L_torso = S["torso"] @ cal.X["torso"]
    L_upper = S["upper_arm"] @ cal.X["upper_arm"]
    L_fore_elbow = S["forearm"] @ cal.X["forearm"]
    L_fore_wrist = S["forearm"] @ cal.forearm_wrist
    L_hand = S["hand"] @ cal.X["hand"]
    sh = zyx_angles(L_torso.T @ L_upper)
    Z_el = L_upper.T @ L_fore_elbow
    el = math.atan2(Z_el[0, 2], Z_el[0, 0])  # Ry(θ): [0,2] = sin θ, [0,0] = cos θ
    wr = zyx_angles(L_fore_wrist.T @ L_hand)
    if cal.elbow is not None:
        # two hinges in series: q4 is the flexion; the pronation the forearm sensor turns with
        # (a distal mount) is the K-Arm's forearm roll q5, which the wrist solve cannot see
        # because the forearm sensor's wrist-side link frame turns with it
        el, pron = cal.elbow.angles((S["upper_arm"].T @ S["forearm"])[None])[0]
        wr[0] += pron
    return np.concatenate([sh, [el], wr])


def unwrap_like(q: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """Shift each angle by a multiple of 2π to stay closest to the previous output."""
    if previous is None:
        return q
    turns = np.subtract(previous, q)
    turns /= 2 * np.pi
    np.rint(turns, out=turns)  # np.round's own ufunc (half to even), without its wrapper
    turns *= 2 * np.pi
    return q + turns


def clamp_to_limits(q: np.ndarray, limits: np.ndarray = JOINT_LIMITS_RAD) -> tuple[np.ndarray, np.ndarray]:
    clamped = np.minimum(np.maximum(q, limits[:, 0]), limits[:, 1])  # np.clip's values, unwrapped
    return clamped, clamped != q
