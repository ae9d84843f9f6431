"""Tracking accuracy and delay on the synthetic operator with realistic IMU noise and drift."""

from __future__ import annotations

import numpy as np
import pytest

from services.arm_tracker.evaluate import delay_ms, evaluate_arm


@pytest.fixture(scope="module")
def result():
    return evaluate_arm(seconds=60.0, seed=3)[0]


def test_calibration_recovers_the_mounts_from_noisy_postures(result):
    assert result["calib_error_deg"]["max"] < 1.0


def test_joint_rmse_within_3_deg_over_60s_with_noise_and_drift(result):
    for name, f in result["filters"].items():
        assert f["joint_rmse_deg"]["mean"] < 3.0, name
        assert max(v for k, v in f["joint_rmse_deg"].items() if k != "mean") < 3.0, name


def test_our_filter_has_less_delay_than_the_papers_low_pass(result):
    d = result["delay_ms"]
    assert d["one_euro"] < d["lowpass"]
    assert d["lowpass"] > 10  # a 10 Hz second-order low-pass really lags ~20 ms


def test_delay_estimator_recovers_a_known_shift():
    from scipy import signal

    rng = np.random.default_rng(0)
    t = np.arange(3000) / 100.0
    sos = signal.butter(2, 2.0, fs=100.0, output="sos")
    truth = signal.sosfiltfilt(sos, np.cumsum(rng.standard_normal((3000, 3)), axis=0), axis=0)
    shifted = np.column_stack([np.interp(t - 0.035, t, truth[:, j]) for j in range(3)])  # 35 ms late
    assert delay_ms(shifted, truth, 100.0) == pytest.approx(35.0, abs=2.0)
