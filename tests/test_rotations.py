"""The batched rotation helpers agree with the one-at-a-time ones, edge cases included."""

from __future__ import annotations

import numpy as np

from common.rotations import exp_so3, exp_so3_many, log_so3, log_so3_many, random_rotation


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
