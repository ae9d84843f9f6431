"""Scores shared by the force evaluations (classical estimators and the TCN), pure numpy.

Kept apart from evaluate.py so that tcn.py can score its folds without importing the evaluator
that imports it (the cycle evaluate ↔ tcn).
"""

from __future__ import annotations

import numpy as np


def r2_score(y: np.ndarray, p: np.ndarray) -> float:
    """Coefficient of determination; NaN for a constant target (no variance to explain)."""
    ss = np.sum((y - y.mean()) ** 2)
    return float(1 - np.sum((y - p) ** 2) / ss) if ss > 0 else float("nan")


def prmse(y: np.ndarray, p: np.ndarray) -> float:
    """RMSE as a percentage of the target's range (the TCN paper's %RMSE), so units cancel."""
    span = float(np.max(y) - np.min(y))
    return float(100 * np.sqrt(np.mean((y - p) ** 2)) / span) if span > 0 else float("nan")


def summarise(r2s: list[float], prmses: list[float]) -> dict:
    a = np.array(r2s)
    return {
        "r2_mean": float(np.nanmean(a)),
        "r2_median": float(np.nanmedian(a)),
        "r2_std": float(np.nanstd(a)),
        "prmse_mean": float(np.nanmean(prmses)),
        "n": len(r2s),
    }
