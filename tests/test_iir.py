"""common/iir.py against scipy.signal: the same filters, the same outputs, block by block."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from common.iir import SosFilter, butter_sos

CASES = [
    (4, (20.0, 450.0), 1000.0, "bandpass"),  # the hand tracker's sEMG band
    (4, (20.0, 200.0), 500.0, "bandpass"),
    (2, 8.0, 100.0, "lowpass"),  # the arm tracker's joint smoothing
    (3, 5.0, 100.0, "lowpass"),
    (2, 30.0, 1000.0, "highpass"),
]


@pytest.mark.parametrize(("order", "cutoff", "fs", "btype"), CASES)
def test_design_has_scipys_frequency_response(order, cutoff, fs, btype):
    ours = butter_sos(order, cutoff, fs, btype)
    theirs = signal.butter(order, cutoff, btype=btype, fs=fs, output="sos")
    w = np.linspace(0.001, np.pi - 0.001, 512)
    _, h_ours = signal.sosfreqz(ours, worN=w)
    _, h_theirs = signal.sosfreqz(theirs, worN=w)
    assert np.max(np.abs(h_ours - h_theirs)) < 1e-9


@pytest.mark.parametrize(("order", "cutoff", "fs", "btype"), CASES)
def test_blocks_of_any_size_give_sosfilts_output(order, cutoff, fs, btype):
    sos = butter_sos(order, cutoff, fs, btype)
    x = np.random.default_rng(0).standard_normal((3000, 3))
    expected = signal.sosfilt(sos, x, axis=0)
    f = SosFilter(sos, channels=3)
    sizes = [1, 5, 7, 64, 65, 200, 2658]  # up to BLOCK, past it, and a long tail
    out, start = [], 0
    for n in sizes:
        out.append(f(x[start : start + n]))
        start += n
    assert start == len(x)
    assert np.max(np.abs(np.concatenate(out) - expected)) < 1e-9
    # the carried state is sosfilt's zi
    _, zf = signal.sosfilt(sos, x, axis=0, zi=np.zeros((sos.shape[0], 2, 3)))
    assert np.allclose(f.state.reshape(sos.shape[0], 2, 3), zf, atol=1e-9)


def test_steady_state_reset_starts_a_constant_input_without_a_transient():
    sos = butter_sos(2, 8.0, 100.0)
    f = SosFilter(sos, channels=2)
    level = np.array([0.7, -1.2])
    f.reset(steady_input=level)
    y = f(np.tile(level, (50, 1)))
    assert np.allclose(y, level, atol=1e-12)


def test_bad_designs_are_refused():
    with pytest.raises(ValueError):
        butter_sos(4, (450.0, 20.0), 1000.0, "bandpass")
    with pytest.raises(ValueError):
        butter_sos(4, 600.0, 1000.0)
    with pytest.raises(ValueError):
        butter_sos(0, 10.0, 100.0)
