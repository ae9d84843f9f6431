"""Synthesising IMU frames in batches gives the same bits as one frame at a time."""

from __future__ import annotations

import numpy as np

from common.arm_model import SEGMENTS
from common.rotations import matrix_to_quat, random_rotation
from common.world.imu import ImuArray, ImuModelConfig
from common.world.operator import SyntheticConfig, SyntheticOperator


def test_measuring_frames_together_equals_measuring_them_one_by_one():
    rng = np.random.default_rng(3)
    links = np.stack([np.stack([random_rotation(rng) for _ in SEGMENTS]) for _ in range(12)])
    t_s = np.arange(12) / 100.0
    together = ImuArray(ImuModelConfig(), np.random.default_rng(4))
    one_by_one = ImuArray(ImuModelConfig(), np.random.default_rng(4))
    # two batches (the second differences its gyro against the first's last frame)
    batches = [together.measure_many(t_s[:7], links[:7]), together.measure_many(t_s[7:], links[7:])]
    measured, gyro, acc = (np.concatenate(parts) for parts in zip(*batches, strict=True))
    for k in range(12):
        frame = one_by_one.measure(float(t_s[k]), dict(zip(SEGMENTS, links[k], strict=True)))
        for i, seg in enumerate(SEGMENTS):
            assert np.array_equal(frame[seg][0], measured[k, i])
            assert np.array_equal(frame[seg][1], gyro[k, i])
            assert np.array_equal(frame[seg][2], acc[k, i])


def test_the_operator_emits_the_same_frames_in_one_block_as_sample_by_sample():
    big, small = (SyntheticOperator(SyntheticConfig(seed=7)) for _ in range(2))
    _, frames_big = big.advance(300)  # 30 IMU frames in one batch
    pieces = [small.advance(1) for _ in range(300)]  # at most one frame per call
    frames_small = [f for _, frames in pieces for f in frames]
    assert [f.index for f in frames_big] == [f.index for f in frames_small] == list(range(30))
    for a, b in zip(frames_big, frames_small, strict=True):
        assert (a.t_s, a.gesture, a.force_n, a.activation, a.phase, a.onset_s, a.fatigue) == (
            b.t_s, b.gesture, b.force_n, b.activation, b.phase, b.onset_s, b.fatigue
        )  # fmt: skip
        assert np.array_equal(a.q_true, b.q_true) and np.array_equal(a.quat_wxyz, b.quat_wxyz)
        for seg in SEGMENTS:
            assert all(np.array_equal(x, y) for x, y in zip(a.sensors[seg], b.sensors[seg], strict=True))
        # the reported quaternion is the orientation's, segment by segment
        quats = [matrix_to_quat(a.sensors[s][0]) for s in SEGMENTS]
        np.testing.assert_array_max_ulp(a.quat_wxyz, np.stack(quats), maxulp=1)
