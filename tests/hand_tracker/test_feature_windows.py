"""Features that share a window share one moving average: each the same to the bit as on its own."""

from __future__ import annotations

import numpy as np

from services.hand_tracker.features import BandPass, FeatureStream, MovingAverage


def test_each_feature_equals_its_own_moving_average_of_the_band_passed_signal():
    rate_hz, channels = 1000.0, 3
    x = np.random.default_rng(0).normal(0, 0.05, (600, channels))
    stream = FeatureStream(rate_hz, channels, mav_s=0.04, envelope_s=0.1, fast_mav_s=0.02, with_wl=True)
    got = [stream(x[i : i + 7]) for i in range(0, 600, 7)]  # 7: not a divisor of any window
    # the reference: one band-pass, then each feature's own moving average, as blocks
    bandpass = BandPass(rate_hz, channels)
    mav, fast, wl, wl_fast = (MovingAverage(n, channels) for n in (40, 20, 40, 20))
    envelope, mav_force = MovingAverage(100, 1), MovingAverage(100, channels)
    last = np.zeros(channels)
    for i, f in zip(range(0, 600, 7), got, strict=True):
        y = bandpass(x[i : i + 7])
        step = np.abs(np.diff(y, axis=0, prepend=last[None, :]))
        last = y[-1]
        assert np.array_equal(f.mav, mav(np.abs(y))) and np.array_equal(f.mav_fast, fast(np.abs(y)))
        assert np.array_equal(f.wl, wl(step)) and np.array_equal(f.wl_fast, wl_fast(step))
        assert np.array_equal(f.envelope, envelope(np.linalg.norm(y, axis=1))[:, 0])
        assert np.array_equal(f.mav_force, mav_force(np.abs(y)))
    plain = FeatureStream(rate_hz, channels)(x[:7])  # without WL or a fast window: None
    assert plain.wl is None and plain.wl_fast is None and plain.mav_fast is None
