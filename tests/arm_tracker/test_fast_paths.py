"""The arm tracker's per-sample shortcuts give the numbers of the plain numpy forms, to the bit."""

from __future__ import annotations

import math

import numpy as np

from common.arm_model import JOINT_LIMITS_RAD
from common.rotations import quat_to_matrix, zyx, zyx_angles
from services.arm_tracker.filters import OneEuro
from services.arm_tracker.joints import clamp_to_limits, unwrap_like


def numpy_quat_to_matrix(q):
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)  # numpy scalars throughout
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # fmt: skip


def numpy_zyx_angles(R):
    sp = min(1.0, max(-1.0, float(-R[2, 0])))
    if abs(sp) > 1 - 1e-9:
        return np.array([np.arctan2(-R[0, 1], R[1, 1]), np.arcsin(sp), 0.0])
    return np.array([np.arctan2(R[1, 0], R[0, 0]), np.arcsin(sp), np.arctan2(R[2, 1], R[2, 2])])


def test_quaternions_and_angles_equal_the_numpy_forms():
    rng = np.random.default_rng(0)
    for q in rng.standard_normal((2000, 4)) * rng.uniform(0.5, 2.0, (2000, 1)):
        R = quat_to_matrix(q)
        assert np.array_equal(R, numpy_quat_to_matrix(q)) and np.array_equal(quat_to_matrix(list(q)), R)
        assert np.array_equal(zyx_angles(R), numpy_zyx_angles(R))
    for pitch in (math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-10):  # the gimbal-lock branch
        R = zyx(0.3, pitch, 0.2)
        assert np.array_equal(zyx_angles(R), numpy_zyx_angles(R))


def test_one_euro_unwrap_and_clamp_equal_the_array_forms():
    rng = np.random.default_rng(1)
    q = np.cumsum(rng.normal(0, 0.2, (300, 7)), axis=0)
    f, x, dx, dt = OneEuro(100.0), None, None, 0.01
    previous = None
    for row in q:
        out = f(row)
        if x is None:
            x, dx = row.copy(), np.zeros(7)
        else:  # the filter's array form
            a_d = 1.0 / (1.0 + (1.0 / (2 * math.pi * f.d_cutoff)) / dt)
            dx = dx + a_d * ((row - x) / dt - dx)
            cutoff = f.min_cutoff + f.beta * np.abs(dx)
            x = x + 1.0 / (1.0 + (1.0 / (2 * math.pi * cutoff)) / dt) * (row - x)
        assert np.array_equal(out, x)
        wrapped = (row + np.pi) % (2 * np.pi) - np.pi
        plain = (
            wrapped
            if previous is None
            else wrapped + 2 * np.pi * np.round((previous - wrapped) / (2 * np.pi))
        )
        assert np.array_equal(unwrap_like(wrapped, previous), plain)
        previous = plain
        clamped, hit = clamp_to_limits(row)
        assert np.array_equal(clamped, np.clip(row, JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1]))
        assert np.array_equal(hit, clamped != row)
