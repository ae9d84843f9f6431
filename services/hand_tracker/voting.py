"""Majority voting over the last few classifier decisions (ties go to the newest)."""

from __future__ import annotations

from collections import deque


class MajorityVote:
    def __init__(self, n: int = 5) -> None:
        self._last: deque[str] = deque(maxlen=max(1, n))
        self._counts: dict[str, int] = {}  # of the decisions in _last, kept as they enter and leave

    def __call__(self, decision: str) -> str:
        counts = self._counts
        if len(self._last) == self._last.maxlen:
            old = self._last[0]
            counts[old] -= 1
            if not counts[old]:
                del counts[old]
        self._last.append(decision)
        counts[decision] = counts.get(decision, 0) + 1
        top = max(counts.values())
        for d in reversed(self._last):
            if counts[d] == top:
                return d
        return decision
