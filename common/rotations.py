"""Rotation helpers shared by the synthetic operator and the arm tracker (numpy, no I/O).

Quaternions are w-x-y-z; rotation matrices act on column vectors; `R_a @ R_b` composes frames
left to right (R_world_link = R_world_parent @ R_parent_link).
"""

from __future__ import annotations

import math

import numpy as np


def rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll)."""
    return rz(yaw) @ ry(pitch) @ rx(roll)


def axis_rotations(axis: str, angles: np.ndarray) -> np.ndarray:
    """rx, ry or rz ("x", "y", "z") of each of n angles: (n, 3, 3), entry for entry the same."""
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]  # the plane it turns, y's the other way
    out = np.zeros((len(angles), 3, 3))
    out[:, 3 - i - j, 3 - i - j] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


def zyx_many(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """`zyx` of n angle triples: (n, 3, 3), one numpy pass."""
    return axis_rotations("z", yaw) @ axis_rotations("y", pitch) @ axis_rotations("x", roll)


def zyx_angles(R: np.ndarray) -> np.ndarray:
    """Inverse of `zyx`: (yaw, pitch, roll), pitch in [-π/2, π/2].

    Near pitch = ±π/2 (gimbal lock) yaw and roll are not separable; roll is then set to 0 and
    the whole rotation about the vertical goes to yaw, so the output stays continuous in R.
    """
    # plain floats and libm's asin/atan2, which numpy's scalar loops call too (without AVX-512:
    # bit for bit; with it numpy may use its own routines, within an ulp): a few µs, not ~40
    (r00, r01, _), (r10, r11, _), (r20, r21, r22) = np.asarray(R).tolist()
    sp = min(1.0, max(-1.0, -r20))
    pitch = math.asin(sp)
    if abs(sp) > 1 - 1e-9:
        return np.array([math.atan2(-r01, r11), pitch, 0.0])
    return np.array([math.atan2(r10, r00), pitch, math.atan2(r21, r22)])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    # np.linalg.norm's own sum (a.dot(a)) and a correctly rounded root, then plain floats: the
    # same bits as numpy scalars, at a quarter of the cost (the arm tracker runs it 400 times a second)
    a = np.asarray(q, dtype=float)
    n = math.sqrt(a.dot(a))
    w, x, y, z = (a / n).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w ≥ 0) of a rotation matrix (Shepperd's method, stable for all R)."""
    m = np.asarray(R, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.empty(4)
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_to_quat_many(R: np.ndarray) -> np.ndarray:
    """`matrix_to_quat` of each of (n, 3, 3) rotations: (n, 4), both of Shepperd's branches as
    masks and the same arithmetic in the same order (the same bits, for the IMU stream)."""
    m = np.asarray(R, dtype=float)
    rows = np.arange(len(m))
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.empty((len(m), 4))
    pos = tr > 0
    s = 2.0 * np.sqrt(tr[pos] + 1.0)
    q[pos, 0] = 0.25 * s
    q[pos, 1] = (m[pos, 2, 1] - m[pos, 1, 2]) / s
    q[pos, 2] = (m[pos, 0, 2] - m[pos, 2, 0]) / s
    q[pos, 3] = (m[pos, 1, 0] - m[pos, 0, 1]) / s
    r = rows[~pos]
    i = np.argmax(m[r][:, [0, 1, 2], [0, 1, 2]], axis=1)
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + m[r, i, i] - m[r, j, j] - m[r, k, k])
    q[r, 0] = (m[r, k, j] - m[r, j, k]) / s
    q[r, 1 + i] = 0.25 * s
    q[r, 1 + j] = (m[r, j, i] + m[r, i, j]) / s
    q[r, 1 + k] = (m[r, k, i] + m[r, i, k]) / s
    q /= np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])[:, None]
    return np.where(q[:, :1] >= 0, q, -q)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis · angle) of R."""
    cos = min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0))
    angle = np.arccos(cos)
    if angle < 1e-9:
        return np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    if np.pi - angle < 1e-6:  # near π: axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        for j in range(3):
            if j != i and R[i, j] + R[j, i] < 0:
                axis[j] = -axis[j]
        return axis / np.linalg.norm(axis) * angle
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w * angle / (2.0 * np.sin(angle))


def exp_so3(w: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = np.asarray(w) / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def exp_so3_many(W: np.ndarray) -> np.ndarray:
    """exp_so3 of each row of an (n, 3) array: (n, 3, 3), one numpy pass (Rodrigues)."""
    W = np.asarray(W, dtype=float)
    angle = np.linalg.norm(W, axis=1)
    safe = np.where(angle < 1e-12, 1.0, angle)
    k = W / safe[:, None]
    K = np.zeros((len(W), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(angle)[:, None, None], (1.0 - np.cos(angle))[:, None, None]
    out = np.eye(3) + s * K + c * (K @ K)
    out[angle < 1e-12] = np.eye(3)
    return out


def log_so3_many(R: np.ndarray) -> np.ndarray:
    """log_so3 of each of (n, 3, 3) rotations: (n, 3); rows near 0 or π as log_so3 does them."""
    R = np.asarray(R, dtype=float)
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    regular = (angle >= 1e-9) & (np.pi - angle >= 1e-6)
    out = np.empty_like(w)
    out[regular] = w[regular] * (angle[regular] / (2.0 * np.sin(angle[regular])))[:, None]
    for i in np.flatnonzero(~regular):
        out[i] = log_so3(R[i])
    return out


def angle_between(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Geodesic distance in radians."""
    return float(np.linalg.norm(log_so3(Ra.T @ Rb)))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.standard_normal(4)
    return quat_to_matrix(q / np.linalg.norm(q))
