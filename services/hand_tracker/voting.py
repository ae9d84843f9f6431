"""Majority voting over the last few classifier decisions (ties go to the newest).

`changing_n`: while the onset rule says the sEMG pattern is changing (onset.py: the decision read
the fast window), the vote counts only the newest `changing_n` decisions, so a change passes the
vote sooner while steady holding keeps the full vote against flicker.
"""

from __future__ import annotations

from collections import Counter, deque
from itertools import islice


class MajorityVote:
    def __init__(self, n: int = 5, changing_n: int | None = None) -> None:
        self._last: deque[str] = deque(maxlen=max(1, n))
        self._counts: dict[str, int] = {}  # of the decisions in _last, kept as they enter and leave
        self.changing_n = (
            self._last.maxlen if changing_n is None else max(1, min(changing_n, self._last.maxlen))
        )

    def __call__(self, decision: str, changing: bool = False) -> str:
        counts = self._counts
        if len(self._last) == self._last.maxlen:
            old = self._last[0]
            counts[old] -= 1
            if not counts[old]:
                del counts[old]
        self._last.append(decision)
        counts[decision] = counts.get(decision, 0) + 1
        if changing and self.changing_n < len(self._last):  # the newest changing_n only
            newest = list(islice(reversed(self._last), self.changing_n))
            short = Counter(newest)
            top = max(short.values())
            return next(d for d in newest if short[d] == top)
        top = max(counts.values())
        for d in reversed(self._last):
            if counts[d] == top:
                return d
        return decision
