"""The human elbow–forearm angles as the live path sends them to the K-Arm, and what that costs (pure).

The live path (joints.py with a two-hinge elbow calibration) sends flexion to q4 and pronation to
the forearm roll q5, then clamps to JOINT_LIMITS_RAD. The K-Arm's two axes are exactly
perpendicular; a person's are not (the carrying angle: the calibrated hinge and twist are 82–90°
apart on the shared set). So even perfect angles put the robot's forearm at another orientation
than the human's: with the robot's frame laid on the human's (elbow on the hinge j₁, roll on the
twist made perpendicular to it), the human's relative rotation R(j₁, θ₁)·R(j₂, θ₂) becomes
R(j₁, q₄)·R(j₂⊥, q₅). The error of that orientation, the angles read back from it, and what
clamping adds are the mapping's own error, apart from any tracking error.
"""

from __future__ import annotations

import numpy as np

from common.arm_model import JOINT_LIMITS_RAD
from common.rotations import exp_so3_many, log_so3_many
from services.arm_tracker.calibration import ForearmCalibration

ELBOW, FOREARM_ROLL = 3, 4  # the K-Arm joints that take flexion and pronation


def to_robot(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) [flexion, pronation] → the K-Arm's (q4, q5), clamped as the live path does, and which were."""
    lo, hi = JOINT_LIMITS_RAD[[ELBOW, FOREARM_ROLL], 0], JOINT_LIMITS_RAD[[ELBOW, FOREARM_ROLL], 1]
    q = np.clip(angles, lo, hi)
    return q, q != angles


def _rotations(axis1: np.ndarray, axis2: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """R(axis1, a) · R(axis2, b) per row (a, b)."""
    return exp_so3_many(np.outer(angles[:, 0], axis1)) @ exp_so3_many(np.outer(angles[:, 1], axis2))


def mapping_error(cal: ForearmCalibration, angles: np.ndarray) -> dict:
    """What the mapping alone costs for human angles `angles` (N, 2), radians (NaN rows ignored):
    the forearm orientation the robot reaches against the human's (unclamped: the axes' geometry;
    clamped: as sent), the angles read back from the robot's orientation, and the clamped share."""
    ok = np.isfinite(angles).all(axis=1)
    a = angles[ok]
    j1 = cal.hinge_upper / np.linalg.norm(cal.hinge_upper)
    j2 = cal.M0 @ cal.twist_fore
    j2_perp = j2 - (j2 @ j1) * j1
    j2_perp /= np.linalg.norm(j2_perp)
    human = _rotations(j1, j2, a)
    q, clamped = to_robot(a)
    out: dict = {"samples": len(a), "axes_angle_deg": float(np.rad2deg(np.arccos(abs(j1 @ j2))))}
    for name, robot_angles in (("unclamped", a), ("clamped", q)):
        robot = _rotations(j1, j2_perp, robot_angles)
        err = np.rad2deg(np.linalg.norm(log_so3_many(np.transpose(human, (0, 2, 1)) @ robot), axis=1))
        back = cal.angles(np.einsum("nij,jk->nik", robot, cal.M0))  # read back as the tracker would
        back_err = np.rad2deg(back - a)
        out[name] = {
            "orientation_rms_deg": float(np.sqrt(np.mean(err**2))),
            "orientation_max_deg": float(np.max(err)),
            "readback_rmse_deg": {
                "elbow": float(np.sqrt(np.mean(back_err[:, 0] ** 2))),
                "forearm_pronation": float(np.sqrt(np.mean(back_err[:, 1] ** 2))),
            },
        }
    out["clamped_share"] = {
        "elbow": float(np.mean(clamped[:, 0])),
        "forearm_pronation": float(np.mean(clamped[:, 1])),
    }
    return out
