"""Which MAV window a gesture decision reads (pure): a shorter one while the pattern changes.

A MAV window trades noise for delay: on the shared 3DC validation split, 25 or 30 ms windows
lose 0.016–0.025 balanced accuracy against 50 ms, while on the synthetic operator they decide
10–20 ms sooner after a change (docs/hand_tracker.md, 2026-12-18). Both windows estimate the same
mean amplitude, so one classifier reads either; they differ only while the amplitude pattern
moves. So each decision reads the long window, unless the fast window's log-MAV has moved away
from it by more than steady holding ever moves it (a quantile of the training data's own
distances): then the pattern is changing and the fast window, which sees only the new part, is read.
"""

from __future__ import annotations

import numpy as np

FAST_FRACTION = 0.5  # the fast window is half the model's window (25 ms at the default 50 ms)
# quantile of the training windows' fast-vs-long distance above which a decision reads the fast
# window: 0.95 cost 0.002 validation accuracy on 3DC (0.9: 0.004, 0.8: 0.010) for the same gain
CHANGE_QUANTILE = 0.95


def change_distance(log_long: np.ndarray, log_fast: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Per row: RMS over channels of (fast − long) log-MAV, in the classifier's feature scales
    (one row, 1-D, in: one distance out, as the decoder asks per block)."""
    z = np.subtract(log_fast, log_long)
    z /= scale
    z *= z
    return np.sqrt(np.add.reduce(z, axis=-1) / z.shape[-1])  # np.mean's sum and division, unwrapped


def fit_change_threshold(log_long: np.ndarray, log_fast: np.ndarray, scale: np.ndarray,
                         quantile: float = CHANGE_QUANTILE) -> float:  # fmt: skip
    """The distance that steady training windows exceed only a (1 − quantile) of the time."""
    return float(np.quantile(change_distance(log_long, log_fast, scale), quantile))


def choose_window(log_long: np.ndarray, log_fast: np.ndarray, scale: np.ndarray,
                  threshold: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The rows each decision reads (fast where the pattern is changing) and that mask."""
    log_long, log_fast = np.atleast_2d(log_long), np.atleast_2d(log_fast)
    fast = change_distance(log_long, log_fast, scale) > threshold
    return np.where(fast[:, None], log_fast, log_long), fast
