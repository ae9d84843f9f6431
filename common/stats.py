"""Percentile summaries, the one way figures are reported."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def summary(values: Sequence[float] | np.ndarray, unit: str = "") -> dict[str, float]:
    """p50/p90/p99/max/mean/n of `values`; keys carry the unit suffix (p50_ms, ...)."""
    a = np.asarray(values, dtype=float)
    sfx = f"_{unit}" if unit else ""
    if a.size == 0:
        return {"n": 0}
    p50, p90, p99 = np.percentile(a, [50, 90, 99])
    return {
        f"p50{sfx}": round(float(p50), 4),
        f"p90{sfx}": round(float(p90), 4),
        f"p99{sfx}": round(float(p99), 4),
        f"max{sfx}": round(float(a.max()), 4),
        f"mean{sfx}": round(float(a.mean()), 4),
        "n": int(a.size),
    }
