"""What every source hands the service: (stream, message) pairs, NaN-free blocks, exact stamps."""

from __future__ import annotations

import numpy as np

from common.messages import Message
from common.streams import Stream

Out = tuple[Stream, Message | bytes]  # an encoded message (replayed) goes out as it is


def sanitize(block: np.ndarray) -> tuple[np.ndarray, int]:
    """Zero NaN/Inf samples (a NaN must never be published as a number); return how many."""
    if block.dtype.kind != "f":
        return block, 0
    bad = ~np.isfinite(block)
    n_bad = int(bad.sum())
    if n_bad:
        block = np.where(bad, 0, block).astype(block.dtype)
    return block, n_bad


def stamp_of(t0_ns: int, index: int, rate_hz: float) -> int:
    """The stamp of sample `index` on a drift-free schedule (start + index / rate)."""
    return t0_ns + round(index * 1e9 / rate_hz)
