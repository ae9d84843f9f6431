"""Majority voting over the last few classifier decisions (ties go to the newest)."""

from __future__ import annotations

from collections import Counter, deque


class MajorityVote:
    def __init__(self, n: int = 5) -> None:
        self._last: deque[str] = deque(maxlen=max(1, n))

    def __call__(self, decision: str) -> str:
        self._last.append(decision)
        counts = Counter(self._last)
        top = max(counts.values())
        for d in reversed(self._last):
            if counts[d] == top:
                return d
        return decision
