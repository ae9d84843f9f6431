"""The batched rotation helpers agree with the one-at-a-time ones, edge cases included."""

from __future__ import annotations

import numpy as np

from common.arm_model import SEGMENTS, segment_orientations, segment_orientations_many
from common.rotations import (
    axis_rotations,
    exp_so3,
    exp_so3_many,
    log_so3,
    log_so3_many,
    matrix_to_quat,
    matrix_to_quat_many,
    random_rotation,
    rx,
    ry,
    rz,
    zyx,
    zyx_many,
)


def test_many_at_once_equals_one_at_a_time_near_zero_and_near_pi_too():
    rng = np.random.default_rng(0)
    axis = np.array([0.0, 0.6, 0.8])
    vectors = np.vstack(
        [rng.normal(0, 1, (50, 3)), np.zeros(3), 1e-13 * axis, (np.pi - 1e-8) * axis, np.pi * axis]
    )
    rotations = np.stack([exp_so3(w) for w in vectors])
    assert np.allclose(exp_so3_many(vectors), rotations, atol=1e-12)
    rotations = np.vstack([rotations, np.stack([random_rotation(rng) for _ in range(20)])])
    assert np.allclose(log_so3_many(rotations), np.stack([log_so3(r) for r in rotations]), atol=1e-9)


def test_batched_quaternions_and_axis_rotations_equal_the_one_at_a_time_ones():
    rng = np.random.default_rng(1)
    axis = np.array([0.0, 0.6, 0.8])
    # random rotations take both of Shepperd's branches (trace ≤ 0 for ~60 % of them); add the
    # identity and turns near π about each axis, where the largest diagonal entry decides
    rotations = np.stack(
        [random_rotation(rng) for _ in range(300)]
        + [np.eye(3), exp_so3((np.pi - 1e-7) * axis)]
        + [exp_so3((np.pi - 1e-3) * e) for e in np.eye(3)]
    )
    one_at_a_time = np.stack([matrix_to_quat(r) for r in rotations])
    # the same arithmetic in the same order; ≤ 1 ulp leaves room for a BLAS whose dot (the
    # one-at-a-time norm) sums in another order (bit-identical with this machine's OpenBLAS)
    np.testing.assert_array_max_ulp(matrix_to_quat_many(rotations), one_at_a_time, maxulp=1)
    angles = rng.uniform(-4, 4, (100, 3))
    for name, one in (("x", rx), ("y", ry), ("z", rz)):
        assert np.array_equal(axis_rotations(name, angles[:, 0]), np.stack([one(a) for a in angles[:, 0]]))
    assert np.array_equal(zyx_many(*angles.T), np.stack([zyx(*a) for a in angles]))


def test_batched_segment_orientations_equal_the_one_frame_ones():
    rng = np.random.default_rng(2)
    torso = np.stack([random_rotation(rng) for _ in range(20)])
    q = rng.uniform(-1.5, 1.5, (20, 7))
    many = segment_orientations_many(torso, q)
    for row in range(20):
        one = segment_orientations(torso[row], q[row])
        assert all(np.array_equal(many[row, i], one[s]) for i, s in enumerate(SEGMENTS))
