"""The K-Arm's forward and inverse kinematics, from its DH table (pure: numpy only).

The robot's MJCF is generated from the same table (`services/robot/mjcf.py` imports it from
here), so a posture this module solves for puts the simulated hand where it says. The closed-loop
operator uses it to find the arm posture that puts the pinch between thumb and index over a block
it sees (the Box and Block Test).
"""

from __future__ import annotations

import math

import numpy as np

from common.arm_model import JOINT_LIMITS_RAD, N_JOINTS

# (alpha, a, d, theta offset) per joint; body i carries hinge i about its local z, its child
# sits at Rz(offset)·Tz(d)·Tx(a)·Rx(α) (standard DH)
DH = [
    (math.pi / 2, 0.0, 0.12, math.pi / 2),
    (math.pi / 2, 0.0, 0.0, -math.pi / 2),
    (-math.pi / 2, 0.0, 0.30, math.pi / 2),
    (math.pi / 2, 0.0, 0.0, 0.0),
    (-math.pi / 2, 0.0, 0.30, 0.0),
    (-math.pi / 2, 0.0, 0.0, -math.pi / 2),
    (0.0, 0.155, 0.0, 0.0),
]
BASE_POS = (0.0, 0.0, 0.9)
# the hand's sites in the palm's frame (the palm sits on the flange, unrotated)
GRASP_CENTRE_M = (0.12, 0.0, 0.045)
PINCH_CENTRE_M = (0.173, 0.025, 0.11)


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# each link's fixed transform from its parent's frame (the previous link's DH step)
_LINK_FIXED = [(np.zeros(3), np.eye(3))] + [
    (np.array([a * math.cos(off), a * math.sin(off), d]), _rz(off) @ _rx(alpha)) for alpha, a, d, off in DH
]


def site_pose(
    q: np.ndarray, site_m: tuple[float, float, float] = PINCH_CENTRE_M
) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of a point of the palm (`site_m`, palm frame) at arm joints q."""
    p, r = np.array(BASE_POS, dtype=float), np.eye(3)
    for i in range(N_JOINTS):
        t, rf = _LINK_FIXED[i]
        p, r = p + r @ t, r @ rf @ _rz(float(q[i]))
    t, rf = _LINK_FIXED[N_JOINTS]
    p, r = p + r @ t, r @ rf  # the flange; the palm on it
    return p + r @ np.asarray(site_m), r


def _rotation_error(r: np.ndarray, r_ref: np.ndarray) -> np.ndarray:
    """The rotation vector (world frame) that turns r into r_ref (small-angle accurate enough
    for a solver that iterates)."""
    e = r_ref @ r.T
    return 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])


def solve_site(target_m: np.ndarray, rotation_ref: np.ndarray, q_seed: np.ndarray,
               site_m: tuple[float, float, float] = PINCH_CENTRE_M, orientation_weight_m: float = 0.1,
               damping: float = 0.01, iterations: int = 60, tol_m: float = 1e-4) -> tuple[np.ndarray, float, float]:  # fmt: skip
    """The arm posture that puts `site_m` at `target_m` with the palm turned as `rotation_ref`
    (damped least squares from `q_seed`, within the joint limits). Returns it, its position error
    (m) and its orientation error (rad): within the joint limits a pose may be out of reach, and
    the solver then trades one for the other. The orientation counts as `orientation_weight_m`
    metres per radian."""
    q = np.clip(np.asarray(q_seed, dtype=float).copy(), JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1])
    target = np.asarray(target_m, dtype=float)
    eps = 1e-6
    for _ in range(iterations):
        p, r = site_pose(q, site_m)
        err = np.r_[target - p, orientation_weight_m * _rotation_error(r, rotation_ref)]
        if np.linalg.norm(err[:3]) < tol_m and np.linalg.norm(err[3:]) < tol_m:
            break
        jac = np.empty((6, N_JOINTS))
        for k in range(N_JOINTS):
            dq = q.copy()
            dq[k] += eps
            pk, rk = site_pose(dq, site_m)
            jac[:3, k] = (pk - p) / eps
            jac[3:, k] = (
                -orientation_weight_m
                * (_rotation_error(rk, rotation_ref) - _rotation_error(r, rotation_ref))
                / eps
            )
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), err)
        q = np.clip(q + step, JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1])
    p, r = site_pose(q, site_m)
    return q, float(np.linalg.norm(target - p)), float(np.linalg.norm(_rotation_error(r, rotation_ref)))
