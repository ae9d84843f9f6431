"""Streaming sEMG features (pure, causal, state carried across blocks; docs/algorithms.md).

Windows are defined in time, not samples, so a 200 Hz Myo recording and the 1 kHz synthetic
stream go through the same code: band-pass 15 Hz to min(500 Hz, just below Nyquist), rectify, mean absolute
value (and, for the classifier's default feature set, waveform length) over 50 ms windows (for
the classifier), and the L2 norm across channels averaged over
250 ms (for the force estimators).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from common.iir import SosFilter, butter_sos

LOW_HZ = 15.0
HIGH_HZ = 500.0  # the paper's upper edge: sEMG holds little power above it
HIGH_FRACTION_OF_NYQUIST = 0.9


def samples_for(seconds: float, rate_hz: float) -> int:
    return max(1, round(seconds * rate_hz))


class BandPass:
    """4th-order Butterworth band-pass, 15 Hz to min(500 Hz, 0.9·Nyquist): 450 Hz at 1 kHz, 90 Hz
    at 200 Hz, 500 Hz at 2 kHz.

    The paper's 15–500 Hz band assumes sampling at 1 kHz or more: its upper edge is clipped to
    0.9·Nyquist, because an edge at or above Nyquist is not a band-pass at all (a 15–500 Hz design
    on a 200 Hz Myo stream would not even be realisable). Where the rate leaves less than an
    octave above 15 Hz (below about 67 Hz sampling) only the 15 Hz high-pass is kept, and
    `band_hz` says so.
    """

    def __init__(self, rate_hz: float, n_channels: int, low_hz: float = LOW_HZ) -> None:
        high = min(HIGH_HZ, HIGH_FRACTION_OF_NYQUIST * rate_hz / 2)
        if high >= 2 * low_hz:
            self.band_hz: tuple[float, float] = (low_hz, high)
            self.sos = butter_sos(4, (low_hz, high), rate_hz, "bandpass")
        else:
            self.band_hz = (low_hz, rate_hz / 2)
            self.sos = butter_sos(4, low_hz, rate_hz, "highpass")
        self._filter = SosFilter(self.sos, n_channels)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._filter(x)


class MovingAverage:
    """Causal moving average over the last `n` rows, exact across block boundaries.

    The running sums are taken along rows of the transposed buffer (one row per column of the
    input): a cumulative sum is sequential either way, so the values are those of np.cumsum down
    the columns, but numpy does it 2-4x faster along the contiguous axis. The output is that
    buffer's transpose (Fortran-ordered, the same values)."""

    def __init__(self, n: int, width: int) -> None:
        self.n = n
        self._tail = np.zeros((width, n))  # the last n inputs, transposed

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = self.n
        buf = np.concatenate([self._tail, (x if x.ndim == 2 else x.reshape(len(x), -1)).T], axis=1)
        c = np.add.accumulate(buf, axis=1)
        out = c[:, n:] - c[:, :-n]
        out /= n
        self._tail = buf[:, -n:]
        return out.T


class Features(NamedTuple):
    mav: np.ndarray  # (n, C) per-channel MAV over the classifier window (50 ms)
    envelope: np.ndarray  # (n,) L2 norm across channels, averaged over the force window (250 ms)
    mav_force: np.ndarray  # (n, C) per-channel MAV over the force window (the ridge model's input)
    mav_fast: np.ndarray | None = None  # (n, C) MAV over a shorter window, if asked for (onset.py)
    wl: np.ndarray | None = (
        None  # (n, C) waveform length (mean |Δx|) over the classifier window, if asked for
    )
    wl_fast: np.ndarray | None = None  # (n, C) the same over the shorter window


# The classifier's feature sets: "mav" is the paper's log-MAV; "mav_wl" adds Hudgins' waveform
# length, the one time-domain feature that helped on the 3DC validation split (ZC and SSC, counted
# over 50 samples, were too noisy: docs/hand_tracker.md, "Gesture features").
GESTURE_FEATURE_SETS = ("mav", "mav_wl")
LOG_FLOOR = 1e-6


def gesture_vector(mav: np.ndarray, wl: np.ndarray | None = None) -> np.ndarray:
    """Rows the classifier reads: log-MAV per channel, then log-WL per channel where given.

    Logs make amplitude differences between people and sessions additive (one offset per channel);
    the MAV columns come first so the rest gate can read them back (np.exp of the first C)."""
    x = np.log(np.atleast_2d(mav) + LOG_FLOOR)
    return x if wl is None else np.column_stack([x, np.log(np.atleast_2d(wl) + LOG_FLOOR)])


class FeatureStream:
    """One block in → per-sample features, all causal.

    Features over the same window share one MovingAverage, their inputs side by side (rectified
    signal | its |Δx| over the classifier's windows, its L2 norm | rectified signal over the force
    window): cumsum works column by column, so each column is the same to the bit as on its own,
    for half the numpy calls (the moving averages were ~15 % of the hand tracker's CPU)."""

    def __init__(self, rate_hz: float, n_channels: int, mav_s: float = 0.05, envelope_s: float = 0.25,
                 fast_mav_s: float | None = None, with_wl: bool = False) -> None:  # fmt: skip
        self.rate_hz = rate_hz
        self.n_channels = n_channels
        self.bandpass = BandPass(rate_hz, n_channels)
        self.with_wl = with_wl
        width = 2 * n_channels if with_wl else n_channels  # MAV, then WL
        self.classifier_window = MovingAverage(samples_for(mav_s, rate_hz), width)
        self.fast_window = MovingAverage(samples_for(fast_mav_s, rate_hz), width) if fast_mav_s else None
        self.force_window = MovingAverage(samples_for(envelope_s, rate_hz), n_channels + 1)  # L2, then MAV
        self._last = np.zeros(n_channels)  # the previous band-passed sample: |Δx| across blocks
        self._newest: tuple[np.ndarray | None, np.ndarray | None] = (None, None)  # windows' last rows

    def __call__(self, block: np.ndarray) -> Features:
        y = self.bandpass(block)
        c = self.n_channels
        # the windows' inputs are written side by side in place, not concatenated: per 5-sample
        # block numpy's per-call cost, not the arithmetic, is what the hand tracker spends
        # one buffer [L2 norm | |y| | |Δx|] (Δx: np.diff's values): the force window reads its first
        # c + 1 columns, the classifier's windows the last c (MAV only) or 2c (MAV + WL)
        buf = np.empty((len(y), 2 * c + 1 if self.with_wl else c + 1))
        buf[:, 1 : c + 1] = y
        if self.with_wl:
            yy = np.concatenate([self._last[None, :], y])
            np.subtract(yy[1:], yy[:-1], out=buf[:, c + 1 :])
            self._last = y[-1]  # y is this call's own array: nothing writes to it later
        np.abs(buf[:, 1:], out=buf[:, 1:])
        np.sqrt(np.add.reduce(y * y, axis=1), out=buf[:, 0])  # np.linalg.norm(y, axis=1)'s sums
        short_in = buf[:, 1:]
        short = self.classifier_window(short_in)
        fast = self.fast_window(short_in) if self.fast_window is not None else None
        force = self.force_window(buf[:, : c + 1])
        self._newest = short[-1], None if fast is None else fast[-1]
        return Features(
            short[:, :c], force[:, 0], force[:, 1:], None if fast is None else fast[:, :c],
            short[:, c:] if self.with_wl else None, fast[:, c:] if self.with_wl and fast is not None else None,
        )  # fmt: skip

    def newest_gesture_vector(self, fast: bool = False) -> np.ndarray:
        """gesture_vector of the last call's newest row, over the model's window or the fast one:
        one log over that window's [MAV | WL] row, which holds the same numbers side by side."""
        row = self._newest[1 if fast else 0]
        if row is None:
            raise ValueError("no such row: a stream without a fast window, or no block yet")
        return np.log(row + LOG_FLOOR)


def features_of(emg: np.ndarray, rate_hz: float, mav_s: float = 0.05, envelope_s: float = 0.25,
                fast_mav_s: float | None = None, with_wl: bool = False) -> Features:  # fmt: skip
    """Whole-recording version of FeatureStream (the same causal filters, one call)."""
    return FeatureStream(rate_hz, emg.shape[1], mav_s, envelope_s, fast_mav_s, with_wl)(emg)


def gesture_rows(feats: Features, features: str, fast: bool = False) -> np.ndarray:
    """The classifier's rows (gesture_vector) of a feature set, over the model's window or the fast one."""
    if features not in GESTURE_FEATURE_SETS:
        raise ValueError(
            f"unknown gesture feature set {features!r}: one of {', '.join(GESTURE_FEATURE_SETS)}"
        )
    mav, wl = (feats.mav_fast, feats.wl_fast) if fast else (feats.mav, feats.wl)
    return gesture_vector(mav, wl if features == "mav_wl" else None)


def moving_sum(x: np.ndarray, n: int) -> np.ndarray:
    """Causal sum over the last n rows (zeros before the start), one pass of cumsum."""
    c = np.cumsum(np.concatenate([np.zeros((n, *x.shape[1:])), x]), axis=0)
    return c[n:] - c[:-n]


TD_FEATURES = ("mav", "wl", "zc", "ssc")


def hudgins_td(emg: np.ndarray, rate_hz: float, window_s: float = 0.05) -> np.ndarray:
    """Hudgins' time-domain set per channel, causal, one row per sample: (n, 4·C) columns
    [log MAV, log WL, ZC, SSC] over the last `window_s` of the band-passed signal.

    WL (waveform length, mean |Δx|) adds the signal's frequency content to its amplitude, ZC and
    SSC (fractions of samples with a zero crossing / slope sign change) its spectral shape; the
    logs make amplitude features additive across people, as for the MAV-only classifier.
    Thresholds are 0 (LibEMG's default): the band-pass already removes the offset.
    """
    y = BandPass(rate_hz, emg.shape[1])(emg.astype(np.float64))
    n = samples_for(window_s, rate_hz)
    d = np.diff(y, axis=0, prepend=y[:1])
    zc = np.zeros_like(y)
    zc[1:] = (y[1:] * y[:-1]) < 0
    ssc = np.zeros_like(y)
    ssc[1:] = (d[1:] * d[:-1]) < 0
    mav, wl = moving_sum(np.abs(y), n) / n, moving_sum(np.abs(d), n) / n
    return np.column_stack(
        [np.log(mav + 1e-6), np.log(wl + 1e-6), moving_sum(zc, n) / n, moving_sum(ssc, n) / n]
    )
